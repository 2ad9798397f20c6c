"""What ``--record FILE`` keeps: decisions as JSON lines a person (or a script without our
code) can read back (``.jsonl``), or every stream of the vehicle in an MCAP file (``.mcap``,
giveway.record)."""

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from giveway.runtime.config import RuntimeConfig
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


def _suffix_paths(paths: list[str] | None, suffix: str) -> list[str]:
    for p in paths or []:
        if Path(p).suffix not in (".jsonl", ".mcap"):
            raise SystemExit(f"--record {p}: give a .jsonl (decisions) or .mcap (every stream) file")
    return [p for p in paths or [] if Path(p).suffix == suffix]


def jsonl_paths(paths: list[str] | None) -> list[str]:
    """The ``--record`` files that get the decisions as JSON lines."""
    return _suffix_paths(paths, ".jsonl")


def mcap_paths(paths: list[str] | None) -> list[str]:
    """The ``--record`` files that get every stream (MCAP)."""
    return _suffix_paths(paths, ".mcap")


@contextlib.contextmanager
def recorded(
    path: str, runtime: RuntimeConfig, emit: Callable[[str], None], *, foxglove: bool = True
) -> Iterator[Any]:
    """An MCAP recorder of the bus for the ``with`` block, recording before it returns (its
    subscriptions reach the router), with the viewer channels unless not ``foxglove``; its
    counts and drops are told at the end."""
    from giveway.record.recorder import Recorder

    recorder = Recorder(Path(path), runtime, foxglove=foxglove)
    try:
        if not recorder.wait_ready():
            emit(f"warning: the recorder of {path} got no probe through the bus; recording anyway")
        yield recorder
    finally:
        summary = recorder.close()
        for line in summary.lines():
            emit(line)
