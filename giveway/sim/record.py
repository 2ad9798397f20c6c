"""Decisions as JSON lines a person (or a script without our code) can read back."""

from typing import Any

from giveway.schemas.v1 import YieldDecision
from giveway.sim.episode import Episode
from giveway.sim.warmup import WARMUP_LEAD


def decision_line(msg: YieldDecision, episode: Episode | None) -> dict[str, Any]:
    """One decision: its episode (scenario and seed), its simulation time ``t`` [s], the SUMO
    vehicle behind each track it names, and the message as it went over the wire. Before any
    episode (the services' start-up fail-safes) the episode's fields are None."""
    if episode is None:
        return {"scenario": None, "episode": None, "t": None, "vehicles": {}, "message": msg.model_dump(mode="json")}
    tracks = {a.track_id for a in getattr(msg.decision, "agents", [])}
    return {
        "scenario": episode.scenario.name,
        "episode": episode.scenario.episode_seed,
        "t": round(msg.source_stamp - episode.stamp_base - WARMUP_LEAD, 3),
        "vehicles": {t: episode.vehicle_of(t) for t in sorted(tracks)},
        "message": msg.model_dump(mode="json"),
    }
