"""Ego on a recorded drive: a longitudinal vehicle model along its route's centreline.

Ego follows the FSM's speed command within its limits (acceleration, braking, jerk), as
SUMO's vehicle does with the closed loop's command; lateral control is out of scope, so ego's
pose is the route centreline's at the distance driven.

Pure: numpy and stdlib.
"""

import math
from dataclasses import dataclass

import numpy as np

from giveway.geometry import arc_lengths, point_at, project


@dataclass(frozen=True)
class Limits:
    max_accel: float  # [m/s²]
    max_decel: float  # [m/s²] the braking the command may ask for
    max_jerk: float = math.inf  # [m/s³] change of acceleration; inf: none (SUMO's model)


@dataclass(frozen=True)
class Motion:
    s: float  # [m] along the route
    v: float  # [m/s]
    a: float = 0.0  # [m/s²]


def step(motion: Motion, command: float, dt: float, limits: Limits) -> Motion:
    """``motion`` after ``dt`` [s] towards the speed ``command`` [m/s]: the acceleration that
    reaches it in one step, within the limits; never backwards."""
    wanted = (max(0.0, command) - motion.v) / dt
    a = min(limits.max_accel, max(-limits.max_decel, wanted))
    if math.isfinite(limits.max_jerk):
        da = limits.max_jerk * dt
        a = min(motion.a + da, max(motion.a - da, a))
    v = motion.v + a * dt
    if v < 0.0:  # it stops within the step
        stop_t = motion.v / -a if a < 0.0 else 0.0
        return Motion(s=motion.s + 0.5 * motion.v * stop_t, v=0.0, a=0.0)
    return Motion(s=motion.s + 0.5 * (motion.v + v) * dt, v=v, a=a)


class Centreline:
    """A route's centreline ((n, 2) [m], n ≥ 2): the pose at a distance along it."""

    def __init__(self, points: np.ndarray) -> None:
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ValueError(f"a centreline needs (n >= 2, 2) points, got shape {pts.shape}")
        keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 0.0])  # repeats add nothing
        self.points = pts[keep]
        self.s = arc_lengths(self.points)

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def pose_at(self, s: float) -> tuple[float, float, float]:
        """(x, y, yaw) at ``s`` [m], clamped to the line's ends."""
        x, y, yaw = point_at(self.points, s)[0]
        return float(x), float(y), float(yaw)

    def project(self, x: float, y: float) -> tuple[float, float]:
        """The distance along the line of the point nearest (x, y), and how far (x, y) is
        from it [m]."""
        foot = project(np.array([[x, y]]), self.points)
        return float(foot.arc_length[0]), float(foot.distance[0])
