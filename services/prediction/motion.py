"""Motion models along a path and off it: the speed profile a driver follows along a mode's
path (keeping its speed, braking comfortably for curves and lower limits ahead), the speed
the filter expects of a driver at its position, the deceleration that halts at a stop line,
and constant speed, constant turn-rate motion for an agent off every lane."""

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from giveway.geometry import wrap_angle
from giveway.services.prediction.arrays import Array
from giveway.services.prediction.path_tables import PathBatch


def profiled_motion(
    batch: PathBatch, v0: Array, t: Array, step: float, going: NDArray[np.bool_], vel: Array
) -> Array:
    """Arc length [m] of each mode at the times ``t`` (k ``step`` [s], k = 0, 1, ...), and
    its speed [m/s] written into ``vel`` (modes, points), for a driver who keeps ``v0`` except
    where the path's speed bound makes it brake at the paths' comfort_decel (to a curve or a
    lower limit ahead), and takes its speed back once past them. Only the modes ``going``
    follow the profile; the others keep ``v0`` (the caller gives them their own).
    ``batch.row`` must be the pose fit's.

    Within a profile segment (PathTables.profile) the bound is sqrt(B - 2 decel s), so each
    segment is an exact constant-speed part followed by an exact braking part; the times at
    the segment ends then place every query."""
    paths = batch.paths
    # a driver no faster than every target speed ahead never brakes
    row = batch.row
    ahead = row + (paths.columns[0].take(row) < batch.s0)
    profiled = going & (v0 > 1e-3) & (v0 > paths.slowest_ahead.take(ahead))
    idx, kept = profiled.nonzero()[0], (~profiled).nonzero()[0]
    s = np.empty((len(v0), len(t)))
    s[kept] = batch.s0.take(kept)[:, None] + v0.take(kept)[:, None] * t
    vel[kept] = v0.take(kept)[:, None]
    if not len(idx):
        return s
    u0, length, decel = v0.take(idx), batch.length.take(idx), paths.comfort_decel
    walk = _walked_segments(batch, idx, u0, horizon=float(t[-1]))
    piece, piece_end = _pieces(walk, u0.repeat(walk.n), length=length, decel=decel, step=step)
    s[idx], vel[idx] = _at_times(piece, piece_end, walk, t=t, length=length, decel=decel)
    return s


class _Walk(NamedTuple):
    """The profile segments each profiled mode walks within the horizon, modes one after
    another, and a last one per mode that stands for its path's end."""

    n: NDArray[np.int64]  # (M,) segments of each mode
    start: NDArray[np.int64]  # (M,) each mode's first segment
    end: NDArray[np.int64]  # (M,) each mode's path-end segment
    sa: Array  # [m] each segment's start (a mode's first: its s0)
    sb: Array  # [m] each segment's end
    bound: Array  # [m^2/s^2] the speed bound B of each segment
    v_start: Array  # [m/s] the bound's speed at its start
    v_end: Array  # [m/s] the bound's speed at its end


def _walked_segments(batch: PathBatch, idx: NDArray[np.int64], u0: Array, *, horizon: float) -> _Walk:
    """The profile segments from the one holding mode ``idx``'s s0 up to the one it reaches
    at its own speed ``u0`` within ``horizon`` [s] (braking only shortens that), and after
    them one that stands for the path's end."""
    paths = batch.paths
    decel = paths.comfort_decel
    row = batch.row.take(idx)
    first, last = paths.profile_segment.take(row), paths.profile_last.take(row)
    s0 = batch.s0.take(idx)
    reach = batch.base.take(idx) + s0 + u0 * horizon
    n = np.minimum(paths.profile_end.searchsorted(reach, side="left"), last) - first + 2
    total = int(n.sum())
    seg_start = np.cumsum(n) - n
    end = seg_start + n - 1
    sa, sb, bound, v_start, v_end = paths.profile.take(
        np.arange(total) + (first - seg_start).repeat(n), axis=0, mode="clip"
    ).T
    # each mode starts within its first segment (the later ones start beyond its s0)
    sa[seg_start] = s0
    v_start[seg_start] = np.sqrt(np.maximum(bound[seg_start] - 2.0 * decel * s0, 0.0))
    return _Walk(n, seg_start, end, sa, sb, bound, v_start, v_end)


def _pieces(walk: _Walk, u: Array, *, length: Array, decel: float, step: float) -> tuple[Array, Array]:
    """Each walked segment's two pieces of motion at the mode's speed ``u`` (one entry per
    segment), as (a, w) such that s = a + (w - c t) t, and the time steps at their ends."""
    sa, sb, bound, v_start, v_end = walk.sa, walk.sb, walk.bound, walk.v_start, walk.v_end
    seg_start = walk.start
    # The constant-speed part ends where the bound falls to u, so braking starts at u, or at
    # once (at the bound's speed) in a segment entered above it; none where u stays under.
    c_end = np.minimum(np.maximum((bound - u * u) / (2.0 * decel), sa), sb)
    t_const = (c_end - sa) / u
    v_brake = np.minimum(np.maximum(u, v_end), v_start)
    t_seg = (v_brake - v_end) / decel
    t_seg += t_const
    t_end = np.cumsum(t_seg)
    t_end -= np.repeat(t_end[seg_start] - t_seg[seg_start], walk.n)
    t_start = t_end - t_seg
    t_brake = t_start + t_const
    # Each segment in two pieces, on each of which s = a + (w - c t) t and the speed is
    # w - 2 c t: at u until t_brake (c = 0, s = sa + u (t - t_start)), then braking from
    # v_brake (c = decel / 2, s following from the bound). The path's end: s = length,
    # standing (its constant-speed piece).
    total = len(sa)
    piece = np.empty((total, 2, 2))  # a, w
    const, brake = piece[:, 0], piece[:, 1]
    np.subtract(sa, u * t_start, out=const[:, 0])
    const[:, 1] = u
    v_lin = v_brake + decel * t_brake
    np.subtract(bound, v_lin * v_lin, out=brake[:, 0])
    brake[:, 0] /= 2.0 * decel
    brake[:, 1] = v_lin
    piece[walk.end, 0, 0], piece[walk.end, 0, 1] = length, 0.0
    # The constant-speed piece runs on 1e-9 s past t_brake so that a query at a segment's
    # start (t = 0 above all) keeps u whatever the times' rounding.
    piece_end = np.empty((total, 2))
    np.minimum(t_brake + 1e-9, t_end, out=piece_end[:, 0])
    piece_end[:, 1] = t_end
    piece_end /= step
    return piece, piece_end


def _at_times(
    piece: Array, piece_end: Array, walk: _Walk, *, t: Array, length: Array, decel: float
) -> tuple[Array, Array]:
    """Arc length and speed of each profiled mode at the times ``t``: each query on its piece,
    the queries before a piece's end and after the previous one's, the path's end taking the
    rest. ``piece_end`` is used up."""
    M, T = len(walk.n), len(t)
    total = len(piece)
    end, seg_start = walk.end, walk.start
    ended = np.minimum(np.ceil(piece_end, out=piece_end), T).astype(np.int64).ravel()
    ended[2 * end] = ended[2 * end + 1] = T
    queries = np.empty_like(ended)
    queries[0] = ended[0]
    np.subtract(ended[1:], ended[:-1], out=queries[1:])
    queries[2 * seg_start] = ended[2 * seg_start]  # each mode's count starts at its t = 0
    at = np.arange(2 * total).repeat(queries).reshape(M, T)
    a, w = piece.reshape(-1, 2).take(at, axis=0).transpose(2, 0, 1)
    ct = (at & 1) * (0.5 * decel * t)  # the braking pieces are the odd ones
    w -= ct
    s_q = w * t
    s_q += a
    # rounding may overshoot a segment's end by a few ulps: harmless but at the path's end
    return np.minimum(s_q, length[:, None], out=s_q), w - ct


def stopping_decel(v0: Array, distance: Array, max_decel: float) -> Array:
    """Deceleration [m/s^2] that halts at ``distance`` [m]: none if inf, at once when there."""
    d = np.asarray(distance, float)
    finite = np.isfinite(d)
    need = np.where(finite & (d > 0.5), v0**2 / (2.0 * np.where(finite & (d > 0.5), d, 1.0)), 0.0)
    at_line = finite & (d <= 0.5)
    return np.where(at_line, max_decel, np.minimum(need, max_decel))


def expected_speeds(batch: PathBatch) -> Array:
    """Speed [m/s] a driver on each mode's path has at its ``s0``: the lowest of every upcoming
    target speed plus what comfortable braking over the distance to it allows. As the square
    root is monotonic, that is one look-up of the path tables' speed bound at the first point
    at or after ``s0`` (the pose fit's segment start, or the next point)."""
    paths = batch.paths
    ahead = batch.row + (paths.columns[0].take(batch.row) < batch.s0)
    room = paths.speed_bound.take(ahead) - 2.0 * paths.comfort_decel * batch.s0
    return np.sqrt(np.maximum(room, 0.0))


def constant_turn_rate(x: Array, y: Array, yaw: Array, v: Array, *, omega: Array, t: Array) -> Array:
    """(agents, points, 5) constant speed, constant yaw-rate ``omega`` [rad/s] trajectories at
    the times ``t`` [s]."""
    tt = t[None, :]
    straight = np.abs(omega) < 1e-3
    w = np.where(straight, 1.0, omega)[:, None]
    heading = yaw[:, None] + omega[:, None] * tt
    vv = v[:, None]
    dx = np.where(
        straight[:, None],
        vv * tt * np.cos(yaw)[:, None],
        vv / w * (np.sin(heading) - np.sin(yaw)[:, None]),
    )
    dy = np.where(
        straight[:, None],
        vv * tt * np.sin(yaw)[:, None],
        -vv / w * (np.cos(heading) - np.cos(yaw)[:, None]),
    )
    out = np.empty((len(x), len(t), 5))
    out[..., 0] = tt
    out[..., 1] = x[:, None] + dx
    out[..., 2] = y[:, None] + dy
    out[..., 3] = wrap_angle(heading)
    out[..., 4] = vv
    return out
