"""Timed trajectories of the lane modes: each mode's arc length and speed over the horizon
(the speed profile, braking to a stop mode's line, waiting at a path's end), then the points
on its path at those arc lengths, all modes at once."""

import numpy as np
from numpy.typing import NDArray

from giveway.services.prediction.arrays import Array
from giveway.services.prediction.lanes import wrap_moderate_angle
from giveway.services.prediction.motion import profiled_motion, stopping_decel
from giveway.services.prediction.path_tables import PathBatch


def lane_trajectories(batch: PathBatch, v: Array, *, t: Array, time_step: float, max_decel: float) -> Array:
    """(modes, points, 5) timed trajectories along each mode's path at the times ``t`` (k
    ``time_step`` [s]) from the speeds ``v`` [m/s]; stop modes brake at most at ``max_decel``."""
    v0 = np.maximum(v, 0.0)
    out = np.empty((len(v0), len(t), 5))
    out[..., 0] = t
    vel = out[..., 4]
    # Drivers keep their speed where the path lets them and slow down comfortably for
    # its curves and lower limits (the profile the weighting expects); stop modes brake
    # to their line instead.
    dist = batch.stop_s - batch.s0
    going = ~np.isfinite(dist)
    s = profiled_motion(batch, v0, t, time_step, going, vel)
    far = s[:, -1].copy()  # s never decreases along a mode
    stops = (~going).nonzero()[0]
    if len(stops):
        _brake_to_lines(s, vel, far, s0=batch.s0, v0=v0, dist=dist, stops=stops, t=t, max_decel=max_decel)
    # Only the few modes that reach their path's end within the horizon are clamped there.
    dead_end = (far >= batch.length).nonzero()[0]
    if len(dead_end):
        s_end, end = s[dead_end], batch.length[dead_end, None]
        vel[dead_end] = np.where(s_end >= end, 0.0, vel[dead_end])  # the mode waits there
        s[dead_end] = np.minimum(s_end, end)
    _place_on_paths(out, s, batch)
    return out


def _brake_to_lines(
    s: Array,
    vel: Array,
    far: Array,
    *,
    s0: Array,
    v0: Array,
    dist: Array,
    stops: NDArray[np.int64],
    t: Array,
    max_decel: float,
) -> None:
    """The stop modes ``stops`` brake to their line ``dist`` [m] ahead: their arc lengths
    ``s``, speeds ``vel`` and furthest arc length ``far``, in place."""
    decel = stopping_decel(v0[stops], dist[stops], max_decel)
    brake, db = stops[decel > 0.0], decel[decel > 0.0]
    v0b = v0[brake]
    t_stop = v0b / db
    tt = np.minimum(t[None, :], t_stop[:, None])
    s[brake] = s0[brake, None] + v0b[:, None] * tt - 0.5 * db[:, None] * tt**2
    vel[brake] = np.where(
        t[None, :] >= t_stop[:, None],
        0.0,
        np.maximum(v0b[:, None] - db[:, None] * t[None, :], 0.0),
    )
    far[brake] = s[brake].max(axis=1)


def _place_on_paths(out: Array, s: Array, batch: PathBatch) -> None:
    """x, y and yaw of each mode's path at the arc lengths ``s`` (used up) into ``out``."""
    # Paths side by side on one axis so that one search serves them all; s stays within
    # [0, length], so the query stays on the mode's own path.
    s += batch.base[:, None]
    q = s.ravel()
    # np.interp's search is fast on queries sorted within each mode (unlike searchsorted's).
    paths = batch.paths
    rows = out.reshape(-1, 5)
    knot = np.interp(q, paths.gs, paths.knots)
    row = knot.real.astype(np.int64)  # the index is >= 0: truncating floors it
    frac = knot.real - row
    x, y, dx, dy, _ = paths.segments.take(row, axis=0).T
    np.multiply(frac, dx, out=rows[:, 1])
    rows[:, 1] += x
    np.multiply(frac, dy, out=rows[:, 2])
    rows[:, 2] += y
    rows[:, 3] = knot.imag
    wrap = paths.wraps.take(batch.first).nonzero()[0]
    if len(wrap):
        out[wrap, :, 3] = wrap_moderate_angle(out[wrap, :, 3])
