"""Contacts between vehicles in a recording: oriented boxes, who was at fault, and the
post-encroachment time at a crossing. The referee of replayed runs judges with these.

Collisions are classified after nuPlan's rules for agents that cannot react (a recorded
vehicle drives on whatever ego does):
- ``stopped_ego``: ego stood (speed ≤ ``stopped_speed``): not at fault;
- ``stopped_track``: ego drove into a standing vehicle: at fault;
- ``active_rear``: the other's centre behind ego's rear bumper (it came from behind): not at
  fault;
- ``active_front``: the other's centre ahead of ego's front bumper (ego drove into it): at
  fault;
- ``active_lateral``: the other beside ego, both moving: at fault — at a give-way area that is
  a priority vehicle ego failed to leave room for, which a recorded driver could not avoid.

Pure: numpy and stdlib.
"""

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from giveway.geometry import arc_lengths

CollisionKind = Literal["stopped_ego", "stopped_track", "active_rear", "active_front", "active_lateral"]
AT_FAULT: dict[CollisionKind, bool] = {
    "stopped_ego": False,
    "stopped_track": True,
    "active_rear": False,
    "active_front": True,
    "active_lateral": True,
}
STOPPED_SPEED = 0.05  # [m/s] at or below: standing (nuPlan's threshold)


@dataclass(frozen=True)
class Box:
    """A vehicle's footprint: centre (x, y) [m], heading yaw [rad], length and width [m],
    and its speed [m/s] at that instant."""

    x: float
    y: float
    yaw: float
    length: float
    width: float
    speed: float = 0.0

    def corners(self) -> np.ndarray:
        """(4, 2): front left, front right, rear right, rear left."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hl, hw = self.length / 2.0, self.width / 2.0
        local = np.array([[hl, hw], [hl, -hw], [-hl, -hw], [-hl, hw]])
        return local @ np.array([[c, s], [-s, c]]) + (self.x, self.y)


def overlap(a: Box, b: Box) -> bool:
    """Whether two oriented boxes overlap (separating axis theorem; touching counts)."""
    ca, cb = a.corners(), b.corners()
    for yaw in (a.yaw, b.yaw):
        for axis in ((math.cos(yaw), math.sin(yaw)), (-math.sin(yaw), math.cos(yaw))):
            pa, pb = ca @ axis, cb @ axis
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


def classify(ego: Box, other: Box, *, stopped_speed: float = STOPPED_SPEED) -> CollisionKind:
    """The kind of a collision between ``ego`` and ``other`` (boxes that overlap), by the
    speeds and where the other's centre is along ego's heading: behind ego's rear bumper,
    ahead of its front bumper, or beside it."""
    if ego.speed <= stopped_speed:
        return "stopped_ego"
    if other.speed <= stopped_speed:
        return "stopped_track"
    along = (other.x - ego.x) * math.cos(ego.yaw) + (other.y - ego.y) * math.sin(ego.yaw)
    if along < -ego.length / 2.0:
        return "active_rear"
    if along > ego.length / 2.0:
        return "active_front"
    return "active_lateral"


def occupancy(t: np.ndarray, s: np.ndarray, *, at: float, half: float) -> tuple[float, float] | None:
    """When a vehicle moving along its path (arc length ``s`` [m] at times ``t`` [s], non-
    decreasing) occupies ``at`` ± ``half`` [m] of it: (entry, exit) [s], interpolated; None if
    it never gets there."""
    lo, hi = at - half, at + half
    if s[-1] < lo or s[0] > hi:
        return None
    entry = float(np.interp(lo, s, t)) if s[0] < lo else float(t[0])
    leave = float(np.interp(hi, s, t)) if s[-1] > hi else float(t[-1])
    return entry, leave


def post_encroachment_time(first: tuple[float, float], second: tuple[float, float]) -> float:
    """PET [s] at a conflict point from each vehicle's (entry, exit) times there: the time
    from the one that was there first leaving to the other arriving (≤ 0: both at once)."""
    (a_in, a_out), (b_in, b_out) = first, second
    if a_in <= b_in:
        return b_in - a_out
    return a_in - b_out


def path_crossing(a: np.ndarray, b: np.ndarray) -> tuple[float, float] | None:
    """Where two polylines ((n, 2) [m]) first cross: the arc length along each (s_a, s_b);
    None if they do not."""
    sa, sb = arc_lengths(a), arc_lengths(b)
    best = None
    for i in range(len(a) - 1):
        p, r = a[i], a[i + 1] - a[i]
        q, d = b[:-1], np.diff(b, axis=0)
        denom = r[0] * d[:, 1] - r[1] * d[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = ((q[:, 0] - p[0]) * d[:, 1] - (q[:, 1] - p[1]) * d[:, 0]) / denom
            v = ((q[:, 0] - p[0]) * r[1] - (q[:, 1] - p[1]) * r[0]) / denom
        hits = np.flatnonzero((denom != 0.0) & (u >= 0.0) & (u <= 1.0) & (v >= 0.0) & (v <= 1.0))
        if hits.size:
            j = int(hits[np.argmin(u[hits])])
            best = (float(sa[i] + u[j] * (sa[i + 1] - sa[i])), float(sb[j] + v[j] * (sb[j + 1] - sb[j])))
            break
    return best
