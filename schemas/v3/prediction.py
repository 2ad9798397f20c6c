"""Multi-modal predicted trajectories, v3: the whole message in columns.

Same information as v2 (``giveway.schemas.v2.prediction``), laid out as one column per
field for all agents and one per field for all modes, each numeric column one msgpack bin
of little-endian values: a 500-agent message is about twenty values on the wire instead
of a map per agent and per mode, and it is checked in a few numpy passes (the v2 readers
built and validated a model per agent and per mode, which cost more than the decision).

Agent ``i`` has ``mode_counts[i]`` modes, the next ones in the mode columns, and
``lane_counts[i]`` lane ids, the next ones in ``lane_ids``; mode ``k`` has
``point_counts[k]`` rows of ``points`` and ``mode_lane_counts[k]`` ids of
``mode_lane_ids``. In Python, ``objects`` gives the agents one by one as v2 did
(``o.object.x``, ``o.modes[j].trajectory``: read-only views of the columns).
"""

from itertools import repeat
from typing import Annotated, Any, NamedTuple

import annotated_types
import numpy as np
from pydantic import (
    Field,
    GetCoreSchemaHandler,
    GetJsonSchemaHandler,
    PrivateAttr,
    SerializationInfo,
    model_validator,
)
from pydantic_core import core_schema

from giveway.schemas.v1.common import (
    MAX_AGENTS,
    MAX_MODES,
    MAX_TRAJECTORY_POINTS,
    Identifier,
    Message,
    Seconds,
)
from giveway.schemas.v1.objects import ObjectClass, TrackedObject, TurnSignal
from giveway.schemas.v2.prediction import POINT_FIELDS, MapRef, ModeKind, first_bad_point

STATE_FIELDS = ("x", "y", "z", "yaw", "v", "width", "length", "height")
MAX_AGENT_LANES = 16
MAX_MODE_LANES = 64


def _field_bounds(name: str) -> tuple[float, float, bool]:
    """[min, max] of TrackedObject's field ``name``, and whether the minimum itself is allowed."""
    low, high, closed = -float("inf"), float("inf"), True
    for limit in TrackedObject.model_fields[name].metadata:
        if isinstance(limit, annotated_types.Ge):
            low, closed = float(limit.ge), True
        elif isinstance(limit, annotated_types.Gt):
            low, closed = float(limit.gt), False
        elif isinstance(limit, annotated_types.Le):
            high = float(limit.le)
    return low, high, closed


# the state columns that TrackedObject bounds (v in [-5, 100] m/s, 0 < width <= 5 m, ...), as it does
_STATE_BOUNDS = {name: _field_bounds(name) for name in ("v", "width", "length", "height")}


class TrackedState(NamedTuple):
    """One agent as perceived (the fields of v1 TrackedObject)."""

    track_id: int
    x: float
    y: float
    z: float
    yaw: float
    v: float
    width: float
    length: float
    height: float
    object_class: str
    turn_signal: str | None


class PredictedMode(NamedTuple):
    kind: str
    probability: float
    lane_ids: list[str]
    trajectory: np.ndarray  # (n, 5) read-only: t [s] from the stamp, x [m], y [m], yaw [rad], v [m/s]


class PredictedAgent(NamedTuple):
    object: TrackedState
    lane_ids: list[str]
    modes: list[PredictedMode]


class _Packed:
    """A numeric column: one msgpack bin of little-endian ``dtype`` values on the wire,
    a read-only numpy array of ``columns`` columns (None: one-dimensional) in Python."""

    def __init__(self, dtype: str, columns: int | None = None) -> None:
        self.dtype, self.columns = np.dtype(dtype), columns

    def _shape(self) -> str:
        return "n" if self.columns is None else f"n x {self.columns}"

    def _array(self, value: Any) -> np.ndarray:
        width = self.dtype.itemsize * (self.columns or 1)
        if isinstance(value, bytes):
            if len(value) % width:
                raise ValueError(
                    f"{len(value)} bytes are not a whole number of {width}-byte rows ({self._shape()} {self.dtype.str})"
                )
            array = np.frombuffer(value, dtype=self.dtype)
            if self.columns is not None:
                array = array.reshape(-1, self.columns)
        elif isinstance(value, np.ndarray | list | tuple):
            empty = np.zeros((0,) if self.columns is None else (0, self.columns), dtype=self.dtype)
            given = np.asarray(value)
            array = self._converted(given if given.size or given.ndim != 1 else empty)
        else:
            raise ValueError(
                f"expected packed {self.dtype.str} values (msgpack bin, {self._shape()}), got {type(value).__name__}"
            )
        want = 1 if self.columns is None else 2
        if array.ndim != want or (self.columns is not None and array.shape[1] != self.columns):
            shape = "a one-dimensional array" if self.columns is None else f"an (n, {self.columns}) array"
            raise ValueError(f"expected {shape}, got shape {array.shape}")
        array.flags.writeable = False
        return array

    def _converted(self, value: np.ndarray) -> np.ndarray:
        """An array built in Python to this column's dtype, refusing what would change a value's kind."""
        if self.dtype.kind in "iu":
            if value.dtype.kind not in "iu":
                raise ValueError(f"expected an integer array, got dtype {value.dtype}")
            limits = np.iinfo(self.dtype)
            if value.size and (value.min() < limits.min or value.max() > limits.max):
                raise ValueError(f"values outside {limits.min} to {limits.max}")
        elif value.dtype.kind not in "fiu":
            raise ValueError(f"expected a numeric array, got dtype {value.dtype}")
        return np.array(value, dtype=self.dtype, order="C")

    def _pack(self, array: np.ndarray, info: SerializationInfo) -> bytes | list:
        if info.mode == "json":
            return array.tolist()
        return array.astype(self.dtype, copy=False).tobytes()

    def __get_pydantic_core_schema__(self, _source: Any, _handler: GetCoreSchemaHandler) -> core_schema.CoreSchema:
        return core_schema.no_info_plain_validator_function(
            self._array,
            serialization=core_schema.plain_serializer_function_ser_schema(self._pack, info_arg=True),
        )

    def __get_pydantic_json_schema__(self, _schema: core_schema.CoreSchema, _handler: GetJsonSchemaHandler) -> dict:
        return {"type": "string", "format": "binary",
                "description": f"{self._shape()} little-endian {self.dtype.name} values"}


Counts = Annotated[np.ndarray, _Packed("<i4")]


class PredictedObjects(Message):
    stamp: Seconds
    source_stamp: Seconds = Field(description="stamp of the ObjectList this answers")
    source_seq: Annotated[int, Field(ge=0)] = Field(description="envelope seq of the ObjectList this answers")
    map: MapRef | None = Field(
        default=None,
        description="the map the modes were predicted on; None: predicted without a map"
        " (every agent at constant velocity)",
    )
    # one row per agent
    track_ids: Annotated[np.ndarray, _Packed("<i4")] = Field(description="(agents,) track ids, 0 <= id < 2^31")
    states: Annotated[np.ndarray, _Packed("<f8", len(STATE_FIELDS))] = Field(
        description="(agents, 8): x [m], y [m], z [m], yaw [rad], v [m/s], width [m], length [m], height [m]"
    )
    object_classes: Annotated[list[ObjectClass], Field(max_length=MAX_AGENTS)]
    turn_signals: Annotated[list[TurnSignal | None], Field(max_length=MAX_AGENTS)]
    lane_counts: Counts = Field(description=f"(agents,) lane ids of each agent, 0 to {MAX_AGENT_LANES}")
    lane_ids: Annotated[list[Identifier], Field(max_length=MAX_AGENTS * MAX_AGENT_LANES)] = Field(
        description="the agents' associated lanes, agent after agent"
    )
    mode_counts: Counts = Field(description=f"(agents,) modes of each agent, 1 to {MAX_MODES}")
    # one row per mode, agent after agent
    kinds: Annotated[list[ModeKind], Field(max_length=MAX_AGENTS * MAX_MODES)]
    probabilities: Annotated[np.ndarray, _Packed("<f8")] = Field(
        description="(modes,) in [0, 1]; each agent's sum to 1 within 1e-3"
    )
    mode_lane_counts: Counts = Field(description=f"(modes,) lane ids each mode follows, 0 to {MAX_MODE_LANES}")
    mode_lane_ids: Annotated[list[Identifier], Field(max_length=MAX_AGENTS * MAX_MODES * MAX_MODE_LANES)] = Field(
        description="the lane sequences the modes follow, mode after mode"
    )
    point_counts: Counts = Field(description=f"(modes,) points of each mode's trajectory, 1 to {MAX_TRAJECTORY_POINTS}")
    # one row per trajectory point, mode after mode
    points: Annotated[np.ndarray, _Packed("<f8", len(POINT_FIELDS))] = Field(
        description="(points, 5): t [s] from the stamp (>= 0, non-decreasing in a mode), x [m], y [m], yaw [rad],"
        " v [m/s]"
    )

    _objects: list[PredictedAgent] | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _columns_agree(self) -> "PredictedObjects":
        problem = column_problem(self)
        if problem is not None:
            raise ValueError(problem)
        return self

    @property
    def objects(self) -> list[PredictedAgent]:
        """The agents one by one (built from the columns once, on first use)."""
        if self._objects is None:
            self._objects = _agents(self)
        return self._objects

    def __eq__(self, other: object) -> bool:
        # pydantic's field-by-field comparison cannot compare arrays
        if not isinstance(other, PredictedObjects):
            return NotImplemented
        return all(_same(getattr(self, f), getattr(other, f)) for f in type(self).model_fields)

    __hash__ = None  # type: ignore[assignment]


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.shape == b.shape and bool(np.array_equal(a, b))
    return bool(a == b)


def column_problem(msg: PredictedObjects) -> str | None:
    """What is wrong with the columns (the first problem found), or None."""
    for check in (_agent_columns, _mode_columns, _state_values, _probability_values, _point_values):
        problem = check(msg)
        if problem is not None:
            return problem
    return None


def _count_problem(name: str, counts: np.ndarray, *, rows: int, low: int, high: int, items: int, of: str) -> str | None:
    if len(counts) != rows:
        return f"{name} has {len(counts)} rows, expected {rows}"
    bad = (counts < low) | (counts > high)
    if bad.any():
        i = int(np.argmax(bad))
        return f"{name}[{i}] = {int(counts[i])}, not {low} to {high}"
    total = int(counts.sum(dtype=np.int64))
    if total != items:
        return f"{name} add up to {total}, but {of} has {items}"
    return None


def _agent_columns(msg: PredictedObjects) -> str | None:
    n = len(msg.track_ids)
    if n > MAX_AGENTS:
        return f"{n} agents, at most {MAX_AGENTS}"
    for name in ("states", "object_classes", "turn_signals"):
        if len(getattr(msg, name)) != n:
            return f"{name} has {len(getattr(msg, name))} rows, but track_ids has {n}"
    if n and int(msg.track_ids.min()) < 0:
        i = int(np.argmin(msg.track_ids))
        return f"track_ids[{i}] = {int(msg.track_ids[i])} is negative"
    return _count_problem("lane_counts", msg.lane_counts, rows=n, low=0, high=MAX_AGENT_LANES,
                          items=len(msg.lane_ids), of="lane_ids") or _count_problem(
        "mode_counts", msg.mode_counts, rows=n, low=1, high=MAX_MODES, items=len(msg.kinds), of="kinds")


def _mode_columns(msg: PredictedObjects) -> str | None:
    m = len(msg.kinds)
    if len(msg.probabilities) != m:
        return f"probabilities has {len(msg.probabilities)} rows, but kinds has {m}"
    return _count_problem("mode_lane_counts", msg.mode_lane_counts, rows=m, low=0, high=MAX_MODE_LANES,
                          items=len(msg.mode_lane_ids), of="mode_lane_ids") or _count_problem(
        "point_counts", msg.point_counts, rows=m, low=1, high=MAX_TRAJECTORY_POINTS, items=len(msg.points),
        of="points")


def _state_values(msg: PredictedObjects) -> str | None:
    states = msg.states
    finite = np.isfinite(states)
    if not finite.all():
        i, j = (int(k) for k in np.argwhere(~finite)[0])
        return f"states[{i}].{STATE_FIELDS[j]} = {states[i, j]} is not a finite number"
    for name, (low, high, closed) in _STATE_BOUNDS.items():
        column = states[:, STATE_FIELDS.index(name)]
        bad = (column < low if closed else column <= low) | (column > high)
        if bad.any():
            i = int(np.argmax(bad))
            return f"states[{i}].{name} = {column[i]}, not {'[' if closed else '('}{low}, {high}]"
    return None


def _probability_values(msg: PredictedObjects) -> str | None:
    p = msg.probabilities
    bad = ~np.isfinite(p) | (p < 0.0) | (p > 1.0)
    if bad.any():
        k = int(np.argmax(bad))
        return f"probabilities[{k}] = {p[k]}, not in [0, 1]"
    if not len(p):
        return None
    counts = msg.mode_counts
    totals = np.add.reduceat(p, np.cumsum(counts) - counts)
    bad = np.abs(totals - 1.0) > 1e-3
    if bad.any():
        i = int(np.argmax(bad))
        return f"agent {i} (track {int(msg.track_ids[i])}): mode probabilities sum to {totals[i]:.4f}, not 1"
    return None


def _point_values(msg: PredictedObjects) -> str | None:
    points, counts = msg.points, msg.point_counts
    if not len(points):
        return None
    problem = first_bad_point(points, counts)
    if problem is None:
        return None
    k, row, what = problem
    at = int(counts[:k].sum()) + row
    return f"points[{at}] (mode {k}, row {row}): {what}"


def _rows(cls: type, columns: Any) -> list:
    """``cls`` (a NamedTuple) of each row of ``columns``, built in C: tuple.__new__ skips the
    class's Python-level __new__, and map() builds hundreds without a Python loop."""
    return list(map(tuple.__new__, repeat(cls), columns))


def _agents(msg: PredictedObjects) -> list[PredictedAgent]:
    states = msg.states.T.tolist() if len(msg.states) else [[] for _ in STATE_FIELDS]
    tracked = _rows(TrackedState, zip(msg.track_ids.tolist(), *states, msg.object_classes, msg.turn_signals,
                                      strict=True))
    points = msg.points
    trajectories = [points[a:b] for a, b in _bounds(msg.point_counts)]
    mode_lanes, lanes = msg.mode_lane_ids, msg.lane_ids
    modes = _rows(PredictedMode, zip(msg.kinds, msg.probabilities.tolist(),
                                     [mode_lanes[a:b] for a, b in _bounds(msg.mode_lane_counts)], trajectories,
                                     strict=True))
    return _rows(PredictedAgent, zip(tracked, [lanes[a:b] for a, b in _bounds(msg.lane_counts)],
                                     [modes[a:b] for a, b in _bounds(msg.mode_counts)], strict=True))


def _bounds(counts: np.ndarray) -> zip:
    """(start, end) of each of consecutive pieces of ``counts`` items."""
    ends = np.cumsum(counts).tolist()
    return zip([0, *ends][: len(ends)], ends, strict=True)


def from_v2(msg: Any) -> PredictedObjects:
    """The v3 form of a v2 PredictedObjects (same content)."""
    objects = [o.object for o in msg.objects]
    modes = [m for o in msg.objects for m in o.modes]
    trajectories = [m.trajectory for m in modes]
    return PredictedObjects(
        stamp=msg.stamp, source_stamp=msg.source_stamp, source_seq=msg.source_seq, map=msg.map,
        track_ids=np.array([o.track_id for o in objects], dtype=np.int64),
        states=np.array([[getattr(o, f) for f in STATE_FIELDS] for o in objects], dtype=float).reshape(
            -1, len(STATE_FIELDS)
        ),
        object_classes=[o.object_class for o in objects],
        turn_signals=[o.turn_signal for o in objects],
        lane_counts=np.array([len(o.lane_ids) for o in msg.objects], dtype=np.int64),
        lane_ids=[lane for o in msg.objects for lane in o.lane_ids],
        mode_counts=np.array([len(o.modes) for o in msg.objects], dtype=np.int64),
        kinds=[m.kind for m in modes],
        probabilities=np.array([m.probability for m in modes], dtype=float),
        mode_lane_counts=np.array([len(m.lane_ids) for m in modes], dtype=np.int64),
        mode_lane_ids=[lane for m in modes for lane in m.lane_ids],
        point_counts=np.array([len(t) for t in trajectories], dtype=np.int64),
        points=np.concatenate(trajectories) if trajectories else np.zeros((0, 5)),
    )
