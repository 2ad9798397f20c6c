"""Core results to wire messages (kept apart from node.py so unit tests can validate them).

``to_message`` builds PredictedObjects v2, the pipeline's stream: each mode's (n, 5)
trajectory array goes into the message as it is (one copy, no per-point Python), and the
message checks all points of all modes in one numpy pass. ``to_v1_message`` builds the
v1 form (5-tuples) for the consumers not yet on v2 (``publish_v1``).
"""

from collections.abc import Sequence
from typing import get_args

import numpy as np

from giveway.schemas import v1, v2
from giveway.schemas.v1 import TrackedObject
from giveway.schemas.v1.common import MAX_TRAJECTORY_POINTS
from giveway.services.prediction.core import CycleResult

_KINDS = frozenset(get_args(v1.ModeKind))


def _probability(p: float) -> float:
    return min(max(float(p), 0.0), 1.0)


def to_message(
    result: CycleResult, objects: Sequence[TrackedObject], *, stamp: float, source_seq: int
) -> v2.PredictedObjects:
    """PredictedObjects v2 answering the ObjectList ``objects`` (its stamp and envelope seq).
    Fully validated; a mode the schema refuses raises its error."""
    mode, agent_of = v2.Mode, v2.PredictedObject
    predicted = [
        agent_of(
            object=objects[agent.index],
            lane_ids=list(agent.lane_ids)[:16],
            modes=[
                mode(
                    kind=m.kind,
                    probability=_probability(m.probability),
                    lane_ids=list(m.lane_ids)[:64],
                    trajectory=m.trajectory,
                )
                for m in agent.modes
            ],
        )
        for agent in result.agents
    ]
    return v2.PredictedObjects(stamp=stamp, source_stamp=stamp, source_seq=source_seq, objects=predicted)


def _points(result: CycleResult) -> list[list[tuple]] | None:
    """Every mode's trajectory as wire tuples, converted in one go, if the modes pass what
    v1 Mode's validators would check (kinds, lane ids, trajectory lengths, finite points with
    t >= 0; probabilities are clamped by the caller); None if any does not."""
    modes = [m for agent in result.agents for m in agent.modes]
    if not modes:
        return []
    for m in modes:
        if m.kind not in _KINDS or not 1 <= len(m.trajectory) <= MAX_TRAJECTORY_POINTS:
            return None
        if not all(0 < len(i) <= 128 for i in m.lane_ids):
            return None
    points = np.concatenate([m.trajectory for m in modes])
    if points.ndim != 2 or points.shape[1] != 5 or not np.isfinite(points).all():
        return None
    if not (points[:, 0] >= 0.0).all():
        return None
    rows = list(zip(*points.T.tolist(), strict=True))  # tuples straight from columns
    ends = np.cumsum([len(m.trajectory) for m in modes]).tolist()
    return [rows[e - len(m.trajectory) : e] for m, e in zip(modes, ends, strict=True)]


def to_v1_message(
    result: CycleResult, objects: Sequence[TrackedObject], *, stamp: float, source_seq: int
) -> v1.PredictedObjects:
    """PredictedObjects v1 answering the ObjectList ``objects`` (its stamp and envelope seq).

    Validating every trajectory point costs more than the prediction cycle, so when the modes
    pass the checks done above in bulk they are built unvalidated; agents and the list are
    still validated (they take the Mode instances as they are and check the probabilities'
    sum). Anything else goes through full validation and raises its error.
    """
    points = _points(result)
    build = v1.Mode if points is None else v1.Mode.model_construct
    predicted = []
    k = 0
    for agent in result.agents:
        modes = []
        for m in agent.modes:
            trajectory = [tuple(p) for p in m.trajectory.tolist()] if points is None else points[k]
            k += 1
            modes.append(
                build(
                    kind=m.kind,
                    probability=_probability(m.probability),
                    lane_ids=list(m.lane_ids)[:64],
                    trajectory=trajectory,
                )
            )
        predicted.append(
            v1.PredictedObject(object=objects[agent.index], lane_ids=list(agent.lane_ids)[:16], modes=modes)
        )
    return v1.PredictedObjects(stamp=stamp, source_stamp=stamp, source_seq=source_seq, objects=predicted)
