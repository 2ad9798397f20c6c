"""Core results to wire messages (kept apart from node.py so unit tests can validate them).

``to_message`` builds PredictedObjects v3, the pipeline's stream: the agents' and the
modes' fields as columns, every mode's trajectory rows in one array, checked by the
schema in a few numpy passes. ``to_v2_message`` builds v2 (a model per agent and mode,
each mode's points packed) and ``to_v1_message`` v1 (5-tuples), for consumers not yet on
v3 (``publish_v2``, ``publish_v1``).
"""

import math
from collections.abc import Sequence
from itertools import chain
from operator import attrgetter
from typing import Any, get_args

import numpy as np
from pydantic import BaseModel

from giveway.schemas import v1, v2, v3
from giveway.schemas.v1 import TrackedObject
from giveway.schemas.v1.common import MAX_AGENTS, MAX_MODES, MAX_TRAJECTORY_POINTS
from giveway.services.prediction.results import CycleResult

_KINDS = frozenset(get_args(v1.ModeKind))
_V2_KINDS = frozenset(get_args(v2.ModeKind))
_F8 = np.dtype("<f8")


def _probability(p: float) -> float:
    return min(max(float(p), 0.0), 1.0)


def _built(model: type[BaseModel], fields: dict[str, Any]) -> Any:
    # What model_construct does, without its per-field bookkeeping: every field is given,
    # and its value was checked by the caller as the model's validators would check it.
    obj = model.__new__(model)
    object.__setattr__(obj, "__dict__", fields)
    object.__setattr__(obj, "__pydantic_fields_set__", set(fields))
    object.__setattr__(obj, "__pydantic_extra__", None)
    object.__setattr__(obj, "__pydantic_private__", None)
    return obj


def _identifiers(ids: Sequence[Any]) -> bool:
    for i in ids:
        if type(i) is not str or not 0 < len(i) <= 128:
            return False
    return True


_STATE = attrgetter(*v3.STATE_FIELDS)


def to_message(
    result: CycleResult,
    objects: Sequence[TrackedObject],
    *,
    stamp: float,
    source_seq: int,
    map_ref: v2.MapRef | None = None,
) -> v3.PredictedObjects:
    """PredictedObjects v3 answering the ObjectList ``objects`` (its stamp and envelope seq),
    predicted on the map ``map_ref`` (None: without a map). Each agent keeps its first
    ``MAX_AGENT_LANES`` lane ids, each mode its first ``MAX_MODE_LANES``; probabilities are
    clamped to [0, 1]. Anything the schema refuses raises its error."""
    agents = result.agents
    tracked = [objects[a.index] for a in agents]
    modes = [m for a in agents for m in a.modes]
    agent_lanes = [a.lane_ids[:v3.MAX_AGENT_LANES] for a in agents]
    mode_lanes = [m.lane_ids[:v3.MAX_MODE_LANES] for m in modes]
    trajectories = [m.trajectory for m in modes]
    return v3.PredictedObjects(
        stamp=stamp, source_stamp=stamp, source_seq=source_seq, map=map_ref,
        track_ids=np.fromiter(map(attrgetter("track_id"), tracked), dtype=np.int64, count=len(tracked)),
        states=np.array(list(map(_STATE, tracked)), dtype=np.float64).reshape(-1, len(v3.STATE_FIELDS)),
        object_classes=list(map(attrgetter("object_class"), tracked)),
        turn_signals=list(map(attrgetter("turn_signal"), tracked)),
        lane_counts=np.fromiter(map(len, agent_lanes), dtype=np.int64, count=len(agents)),
        lane_ids=list(chain.from_iterable(agent_lanes)),
        mode_counts=np.fromiter((len(a.modes) for a in agents), dtype=np.int64, count=len(agents)),
        kinds=list(map(attrgetter("kind"), modes)),
        probabilities=np.clip(
            np.fromiter(map(attrgetter("probability"), modes), dtype=np.float64, count=len(modes)), 0.0, 1.0
        ),
        mode_lane_counts=np.fromiter(map(len, mode_lanes), dtype=np.int64, count=len(modes)),
        mode_lane_ids=list(chain.from_iterable(mode_lanes)),
        point_counts=np.fromiter(map(len, trajectories), dtype=np.int64, count=len(modes)),
        points=np.concatenate(trajectories) if trajectories else np.zeros((0, 5)),
    )


def to_v2_message(
    result: CycleResult,
    objects: Sequence[TrackedObject],
    *,
    stamp: float,
    source_seq: int,
    map_ref: v2.MapRef | None = None,
) -> v2.PredictedObjects:
    """PredictedObjects v2 answering the ObjectList ``objects`` (its stamp and envelope seq),
    predicted on the map ``map_ref`` (None: without a map).

    Validating it item by item (a model per agent and per mode) costs about as much as the
    prediction cycle, so when everything passes the schema's checks done here in bulk the
    message is assembled from the checked values; anything else goes through full
    validation, which raises the schema's error.
    """
    built = _checked_message(result, objects, stamp=stamp, source_seq=source_seq, map_ref=map_ref)
    if built is not None:
        return built
    return _validated_message(result, objects, stamp=stamp, source_seq=source_seq, map_ref=map_ref)


def _checked_message(
    result: CycleResult,
    objects: Sequence[TrackedObject],
    *,
    stamp: float,
    source_seq: int,
    map_ref: v2.MapRef | None = None,
) -> v2.PredictedObjects | None:
    """The message, if every value passes what v2's validators check (None if one does not):
    the stamps, seq and list bounds, each agent's tracked object, lane ids and 1 to
    MAX_MODES modes whose probabilities sum to 1, each mode's kind, probability, lane ids
    and (n, 5) numeric trajectory of 1 to MAX_TRAJECTORY_POINTS points, all of them finite
    with t >= 0 and non-decreasing."""
    agents = result.agents
    if (
        not (isinstance(stamp, float) or type(stamp) is int)
        or not (math.isfinite(stamp) and stamp >= 0.0)
        or type(source_seq) is not int
        or source_seq < 0
        or len(agents) > MAX_AGENTS
        or not (map_ref is None or isinstance(map_ref, v2.MapRef))
    ):
        return None
    predicted, mode_fields, trajectories = [], [], []
    for agent in agents:
        obj, lane_ids = objects[agent.index], list(agent.lane_ids[:v3.MAX_AGENT_LANES])
        if not isinstance(obj, TrackedObject) or not _identifiers(lane_ids) or not 1 <= len(agent.modes) <= MAX_MODES:
            return None
        modes, total = [], 0.0
        for kind, probability, mode_lanes, trajectory in agent.modes:
            mode_lanes = list(mode_lanes[:v3.MAX_MODE_LANES])
            if (
                type(kind) is not str
                or kind not in _V2_KINDS
                or not _identifiers(mode_lanes)
                or type(trajectory) is not np.ndarray
                or trajectory.ndim != 2
                or trajectory.shape[1] != 5
                or not 1 <= len(trajectory) <= MAX_TRAJECTORY_POINTS
            ):
                return None
            probability = _probability(probability)
            if probability != probability:  # NaN passes the clamp
                return None
            total += probability
            # the trajectory goes in once all points are checked, below
            fields = {"kind": kind, "probability": probability, "lane_ids": mode_lanes, "trajectory": None}
            mode_fields.append(fields)
            modes.append(_built(v2.Mode, fields))
            trajectories.append(trajectory)
        if abs(total - 1.0) > 1e-3:
            return None
        predicted.append(_built(v2.PredictedObject, {"object": obj, "lane_ids": lane_ids, "modes": modes}))
    if trajectories and not _put_trajectories(trajectories, mode_fields):
        return None
    return _built(
        v2.PredictedObjects,
        {
            "stamp": float(stamp),
            "source_stamp": float(stamp),
            "source_seq": source_seq,
            "objects": predicted,
            "map": map_ref,
        },
    )


def _put_trajectories(trajectories: list[np.ndarray], mode_fields: list[dict[str, Any]]) -> bool:
    """Each mode's (n, 5) trajectory into its fields, as float64 rows of one read-only buffer,
    if all points are numeric and finite, with t >= 0 and non-decreasing in each (False if
    not, and nothing is put)."""
    if not {t.dtype.kind for t in trajectories} <= {"f", "i", "u"}:
        return False
    points = np.concatenate(trajectories, dtype=_F8)
    lengths = np.fromiter(map(len, trajectories), dtype=np.int64, count=len(trajectories))
    ends = np.cumsum(lengths)
    starts = ends - lengths
    t = points[:, 0]
    backwards = t[1:] < t[:-1]
    backwards[starts[1:] - 1] = False  # a trajectory starts anew
    if not (np.isfinite(points).all() and (t[starts] >= 0.0).all() and not backwards.any()):
        return False
    # One read-only buffer: each mode's trajectory is a view of its rows (v2's read-only
    # (n, 5) float64 array), shared with nobody who could change it.
    points.flags.writeable = False
    for fields, a, b in zip(mode_fields, starts.tolist(), ends.tolist(), strict=True):
        fields["trajectory"] = points[a:b]
    return True


def _validated_message(
    result: CycleResult,
    objects: Sequence[TrackedObject],
    *,
    stamp: float,
    source_seq: int,
    map_ref: v2.MapRef | None = None,
) -> v2.PredictedObjects:
    mode, agent_of = v2.Mode, v2.PredictedObject
    predicted = [
        agent_of(
            object=objects[agent.index],
            lane_ids=list(agent.lane_ids)[:v3.MAX_AGENT_LANES],
            modes=[
                mode(
                    kind=m.kind,
                    probability=_probability(m.probability),
                    lane_ids=list(m.lane_ids)[:v3.MAX_MODE_LANES],
                    trajectory=m.trajectory,
                )
                for m in agent.modes
            ],
        )
        for agent in result.agents
    ]
    return v2.PredictedObjects(
        stamp=stamp, source_stamp=stamp, source_seq=source_seq, objects=predicted, map=map_ref
    )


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
                    lane_ids=list(m.lane_ids)[:v3.MAX_MODE_LANES],
                    trajectory=trajectory,
                )
            )
        predicted.append(
            v1.PredictedObject(
                object=objects[agent.index], lane_ids=list(agent.lane_ids)[:v3.MAX_AGENT_LANES], modes=modes
            )
        )
    return v1.PredictedObjects(stamp=stamp, source_stamp=stamp, source_seq=source_seq, objects=predicted)
