"""Core results to v1 wire messages (kept apart from node.py so unit tests can validate them)."""

from collections.abc import Sequence

from giveway.schemas.v1 import Mode, PredictedObject, PredictedObjects, TrackedObject
from giveway.services.prediction.core import CycleResult


def to_message(
    result: CycleResult, objects: Sequence[TrackedObject], *, stamp: float, source_seq: int
) -> PredictedObjects:
    """PredictedObjects answering the ObjectList ``objects`` (its stamp and envelope seq)."""
    predicted = []
    for agent in result.agents:
        modes = [
            Mode(
                kind=m.kind,
                probability=min(max(m.probability, 0.0), 1.0),
                lane_ids=list(m.lane_ids)[:64],
                trajectory=[tuple(p) for p in m.trajectory.tolist()],
            )
            for m in agent.modes
        ]
        predicted.append(
            PredictedObject(
                object=objects[agent.index], lane_ids=list(agent.lane_ids)[:16], modes=modes
            )
        )
    return PredictedObjects(
        stamp=stamp, source_stamp=stamp, source_seq=source_seq, objects=predicted
    )
