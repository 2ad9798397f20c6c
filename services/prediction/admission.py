"""Input admission: which agents of an ObjectList are predicted (finite pose and speed, a
track id once), read into arrays in one pass, and why each of the others is rejected."""

from collections.abc import Sequence
from operator import attrgetter
from typing import NamedTuple

import numpy as np

from giveway.schemas.v1 import TrackedObject
from giveway.services.prediction.arrays import Array
from giveway.services.prediction.signals import SIDE


class Admitted(NamedTuple):
    """The agents to predict, in input order, and the rejected ones."""

    ids: list[int]  # track ids
    valid: list[int]  # indices in the input list
    cols: Array  # (agents, 4): x [m], y [m], yaw [rad], v [m/s]
    sides: list[int]  # indicator sides (SIDE, 0: none)
    rejected: list[tuple[int, str]]  # (input index, reason)


_fields = attrgetter("track_id", "turn_signal", "x", "y", "yaw", "v")


def admit(objects: Sequence[TrackedObject]) -> Admitted:
    """The agents to predict, and the (index, reason) of those rejected: non-finite values, a
    track id seen twice."""
    rejected: list[tuple[int, str]] = []
    if not objects:
        return Admitted([], [], np.zeros((0, 4)), [], rejected)
    # One pass of attribute reads (pydantic fields go through BaseModel's __getattr__ hook).
    ids, signals, *columns = zip(*map(_fields, objects), strict=True)
    ids, cols = list(ids), np.array(columns, float).T
    sides = [SIDE.get(s, 0) for s in signals]
    if np.isfinite(cols).all() and len(set(ids)) == len(ids):
        return Admitted(ids, list(range(len(ids))), cols, sides, rejected)  # the usual list: no copies
    valid = []
    seen: set[int] = set()
    for i, (tid, ok) in enumerate(zip(ids, np.isfinite(cols).all(axis=1).tolist(), strict=True)):
        if not ok:
            rejected.append((i, f"track {tid}: non-finite pose or speed"))
        elif tid in seen:
            rejected.append((i, f"track {tid}: appears twice in one ObjectList"))
        else:
            seen.add(tid)
            valid.append(i)
    return Admitted([ids[i] for i in valid], valid, cols[valid], [sides[i] for i in valid], rejected)
