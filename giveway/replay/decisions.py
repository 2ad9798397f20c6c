"""``giveway replay --decisions FILE.jsonl``: every YieldDecision of the giveway policy's
runs as one JSON line, tagged with the run it came in: the ego track, the recording's time
``t`` [s] of the frame it answers, and the message as it went over the wire. Before the
first run (the services' start-up fail-safes) ``track`` and ``t`` are None."""

import json
import threading
from pathlib import Path
from typing import Any

from giveway.schemas.v1 import YieldDecision
from giveway.sim.warmup import WARMUP_LEAD


def line(msg: YieldDecision, run: tuple[int, float] | None) -> dict[str, Any]:
    """One decision's JSON line; ``run``: (ego track id, the run's stamp base [s]) or None."""
    if run is None:
        return {"track": None, "t": None, "message": msg.model_dump(mode="json")}
    track, base = run
    t = round(msg.source_stamp - base - WARMUP_LEAD, 3)
    return {"track": track, "t": t, "message": msg.model_dump(mode="json")}


class ReplayDecisionLog:
    """The file; ``started`` names the run the decisions from then on belong to."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file = path.open("w")
        self._lock = threading.Lock()
        self._run: tuple[int, float] | None = None

    def started(self, track: int, stamp_base: float) -> None:
        with self._lock:
            self._run = (track, stamp_base)

    def __call__(self, msg: YieldDecision) -> None:
        with self._lock:
            self._file.write(json.dumps(line(msg, self._run)) + "\n")

    def close(self) -> None:
        with self._lock:
            self._file.close()
