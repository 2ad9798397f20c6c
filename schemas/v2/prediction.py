"""Multi-modal predicted trajectories, v2: each mode's points travel packed.

Same information as v1 (``giveway.schemas.v1.prediction``), but a mode's trajectory is one
msgpack bin of ``n`` little-endian float64 rows ``(t [s], x [m], y [m], yaw [rad], v [m/s])``,
40 bytes a point, instead of a list of 5-tuples: a 100-agent message then decodes without
one Python float per number. In Python ``Mode.trajectory`` is an ``(n, 5)`` read-only
float64 array.

The values of every mode's points (finite, t >= 0 and non-decreasing) are checked by
:class:`PredictedObjects` for all its modes in one numpy pass, as checking them mode by
mode costs more than decoding the message (see docs/ARCHITECTURE.md "Streams and keys").
A ``Mode`` on its own checks only the shape.

Decoded with the readers' context (``DECODE_CONTEXT``), the message also turns all modes'
packed points into arrays at once (views of one read-only buffer) and checks every agent's
probability sum in one pass, instead of mode by mode and agent by agent.
"""

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    Field,
    GetCoreSchemaHandler,
    GetJsonSchemaHandler,
    SerializationInfo,
    ValidationInfo,
    model_validator,
)
from pydantic_core import core_schema

from giveway.schemas.v1.common import (
    BULK_CHECKS,
    MAX_AGENTS,
    MAX_MODES,
    MAX_TRAJECTORY_POINTS,
    Identifier,
    Message,
    Probability,
    Seconds,
)
from giveway.schemas.v1.objects import TrackedObject

ModeKind = Literal["forward", "left", "right", "stop", "constant_velocity"]

POINT_FIELDS = ("t", "x", "y", "yaw", "v")
POINT_BYTES = 8 * len(POINT_FIELDS)
_DTYPE = np.dtype("<f8")


def _points(value: Any) -> np.ndarray:
    """Packed bytes (the wire form) or an (n, 5) array (built in Python) to a read-only
    (n, 5) float64 array; never shares a buffer its creator could still change."""
    if isinstance(value, bytes):
        if len(value) % POINT_BYTES:
            raise ValueError(
                f"{len(value)} bytes are not a whole number of {POINT_BYTES}-byte points "
                "(t, x, y, yaw, v as little-endian float64)"
            )
        points = np.frombuffer(value, dtype=_DTYPE).reshape(-1, len(POINT_FIELDS))
    elif isinstance(value, np.ndarray):
        if value.ndim != 2 or value.shape[1] != len(POINT_FIELDS):
            raise ValueError(f"expected an (n, 5) array of (t, x, y, yaw, v), got shape {value.shape}")
        if value.dtype.kind not in "fiu":
            raise ValueError(f"expected a float array, got dtype {value.dtype}")
        points = np.array(value, dtype=_DTYPE, order="C")
    else:
        raise ValueError(
            "expected packed little-endian float64 points (msgpack bin, n x 5), "
            f"got {type(value).__name__}"
        )
    if not 1 <= len(points) <= MAX_TRAJECTORY_POINTS:
        raise ValueError(f"{len(points)} points; a trajectory has 1 to {MAX_TRAJECTORY_POINTS}")
    points.flags.writeable = False
    return points


def _bulk(info: ValidationInfo) -> bool:
    context = info.context
    return context is not None and context.get(BULK_CHECKS, False)


def _points_or_packed(value: Any, info: ValidationInfo) -> np.ndarray | bytes:
    """As :func:`_points`; with the readers' context, packed bytes of a whole number of 1 to
    MAX_TRAJECTORY_POINTS points stay bytes, for PredictedObjects to turn into arrays
    together with every other mode's."""
    if type(value) is bytes and _bulk(info):
        n, rest = divmod(len(value), POINT_BYTES)
        if not rest and 1 <= n <= MAX_TRAJECTORY_POINTS:
            return value
    return _points(value)


def _pack(points: np.ndarray, info: SerializationInfo) -> bytes | list[list[float]]:
    if info.mode == "json":
        return points.tolist()
    return points.astype(_DTYPE, copy=False).tobytes()


class _PackedPoints:
    """Pydantic schema of a packed trajectory: validated by :func:`_points`, dumped as bytes."""

    def __get_pydantic_core_schema__(self, _source: Any, _handler: GetCoreSchemaHandler) -> core_schema.CoreSchema:
        return core_schema.with_info_plain_validator_function(
            _points_or_packed,
            serialization=core_schema.plain_serializer_function_ser_schema(_pack, info_arg=True),
        )

    def __get_pydantic_json_schema__(self, _schema: core_schema.CoreSchema, _handler: GetJsonSchemaHandler) -> dict:
        return {
            "type": "string",
            "format": "binary",
            "description": "n x (t [s], x [m], y [m], yaw [rad], v [m/s]) little-endian float64, "
            f"1 <= n <= {MAX_TRAJECTORY_POINTS}",
        }


Trajectory = Annotated[np.ndarray, _PackedPoints()]


class Mode(Message):
    kind: ModeKind
    probability: Probability
    lane_ids: Annotated[list[Identifier], Field(max_length=64, description="lane sequence the mode follows")]
    trajectory: Trajectory = Field(
        description="(n, 5) read-only: t [s] from the stamp, x [m], y [m], yaw [rad], v [m/s]"
    )

    def __eq__(self, other: object) -> bool:
        # pydantic's field-by-field comparison cannot compare arrays
        if not isinstance(other, Mode):
            return NotImplemented
        return (self.kind, self.probability, self.lane_ids) == (
            other.kind,
            other.probability,
            other.lane_ids,
        ) and np.array_equal(self.trajectory, other.trajectory)


class PredictedObject(Message):
    object: TrackedObject
    lane_ids: Annotated[list[Identifier], Field(max_length=16, description="lanes the agent is associated to")]
    modes: Annotated[list[Mode], Field(min_length=1, max_length=MAX_MODES)]

    @model_validator(mode="after")
    def _probabilities_sum_to_one(self, info: ValidationInfo) -> "PredictedObject":
        if _bulk(info):
            return self  # PredictedObjects checks every agent's sum at once
        total = sum(m.probability for m in self.modes)
        if abs(total - 1.0) > 1e-3:
            raise ValueError(f"mode probabilities sum to {total:.4f}, not 1")
        return self


class MapRef(Message):
    """A map version: the ``map_id`` and ``content_hash`` of its MapLanes."""

    map_id: Identifier
    content_hash: Annotated[str, Field(min_length=8, max_length=128)]

    @classmethod
    def of(cls, lanes: Any) -> "MapRef":
        """The version of a MapLanes (or StopLines) message."""
        return cls(map_id=lanes.map_id, content_hash=lanes.content_hash)


class PredictedObjects(Message):
    stamp: Seconds
    source_stamp: Seconds = Field(description="stamp of the ObjectList this answers")
    source_seq: Annotated[int, Field(ge=0)] = Field(description="envelope seq of the ObjectList this answers")
    objects: Annotated[list[PredictedObject], Field(max_length=MAX_AGENTS)]
    map: MapRef | None = Field(
        default=None,
        description="the map the modes were predicted on (since v2.2); None: predicted without a map"
        " (every agent at constant velocity), or by a producer older than v2.2",
    )

    @model_validator(mode="after")
    def _points_are_valid(self, info: ValidationInfo) -> "PredictedObjects":
        modes = [m for o in self.objects for m in o.modes]
        if not modes:
            return self
        if _bulk(info):
            _check_sums(self.objects, modes)
            points, lens = _unpacked(modes)
        else:
            points, lens = _joined([m.trajectory for m in modes])
        problem = first_bad_point(points, lens)
        if problem is not None:
            k, row, what = problem
            i, j = _mode_at(self.objects, k)
            raise ValueError(f"objects[{i}].modes[{j}].trajectory[{row}]: {what}")
        return self


def _check_sums(objects: list[PredictedObject], modes: list[Mode]) -> None:
    """Every agent's mode probabilities sum to 1 (within 1e-3), in one pass."""
    counts = np.fromiter((len(o.modes) for o in objects), dtype=np.int64, count=len(objects))
    probabilities = np.fromiter((m.probability for m in modes), dtype=np.float64, count=len(modes))
    totals = np.add.reduceat(probabilities, np.cumsum(counts) - counts)
    bad = np.abs(totals - 1.0) > 1e-3
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"objects[{i}]: mode probabilities sum to {totals[i]:.4f}, not 1")


def _unpacked(modes: list[Mode]) -> tuple[np.ndarray, np.ndarray]:
    """All modes' points as one read-only (n, 5) array, each mode's trajectory a view of its
    rows (those still packed: see ``_points_or_packed``), and each mode's point count."""
    trajectories = [m.trajectory for m in modes]
    if all(type(t) is bytes for t in trajectories):
        points = np.frombuffer(b"".join(trajectories), dtype=_DTYPE).reshape(-1, len(POINT_FIELDS))
        lens = np.fromiter(map(len, trajectories), dtype=np.int64, count=len(trajectories)) // POINT_BYTES
    else:
        points, lens = _joined([_points(t) if type(t) is bytes else t for t in trajectories])
        points.flags.writeable = False
    ends = np.cumsum(lens).tolist()
    start = 0
    for m, end in zip(modes, ends, strict=True):
        m.__dict__["trajectory"] = points[start:end]  # a frozen model: set once, while validating
        start = end
    return points, lens


def _joined(arrays: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The (n, 5) arrays one after the other in one new array, and each one's row count."""
    return np.concatenate(arrays), np.fromiter(map(len, arrays), dtype=np.int64, count=len(arrays))


def first_bad_point(points: np.ndarray, lens: np.ndarray) -> tuple[int, int, str] | None:
    """(trajectory, row, problem) of the first point that is not finite, has t < 0, or goes
    back in time; None when all are valid. One pass over the points of all trajectories,
    one after the other in ``points``, ``lens`` of them each."""
    starts = np.cumsum(lens) - lens
    t = points[:, 0]
    finite = np.isfinite(points).all(axis=1)
    backwards = np.zeros(len(t), dtype=bool)
    backwards[1:] = t[1:] < t[:-1]
    backwards[starts] = t[starts] < 0.0
    bad = ~finite | backwards
    if not bad.any():
        return None
    at = int(np.argmax(bad))
    k = int(np.searchsorted(starts, at, side="right")) - 1
    row = at - int(starts[k])
    p = points[at]
    if not finite[at]:
        name = POINT_FIELDS[int(np.argmin(np.isfinite(p)))]
        return k, row, f"{name} = {p[POINT_FIELDS.index(name)]} is not a finite number"
    if row == 0:
        return k, row, f"t = {p[0]} s is negative"
    return k, row, f"t = {p[0]} s is before the previous point's {points[at - 1, 0]} s"


def _mode_at(objects: list[PredictedObject], k: int) -> tuple[int, int]:
    for i, o in enumerate(objects):
        if k < len(o.modes):
            return i, k
        k -= len(o.modes)
    raise IndexError(k)
