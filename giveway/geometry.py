"""Pure numpy geometry shared by the services (they may not import each other).

Polylines are ``(N, 2)`` or ``(N, 3)`` float arrays of ``x [m], y [m][, yaw [rad]]``.
Distance along a path is the sum of segment lengths (paper section 4.1, Figure 3).
"""

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def wrap_angle(angle: Array | float) -> Array | float:
    """Angle(s) wrapped into [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def approach_side(ego_yaw: float, other_yaw: float) -> str:
    """Where traffic heading ``other_yaw`` [rad] comes from, seen by one heading ``ego_yaw``:
    ``right`` when it heads 45–135° to the left of ego (it crosses from ego's right),
    ``left`` when 45–135° to the right, ``oncoming`` or ``same way`` otherwise."""
    turn = math.remainder(other_yaw - ego_yaw, math.tau)
    if math.pi / 4 < turn < 3 * math.pi / 4:
        return "right"
    if -3 * math.pi / 4 < turn < -math.pi / 4:
        return "left"
    return "oncoming" if abs(turn) >= 3 * math.pi / 4 else "same way"


def arc_lengths(xy: Array) -> Array:
    """Cumulative distance along a polyline, starting at 0 [m]."""
    seg = np.hypot(np.diff(xy[:, 0]), np.diff(xy[:, 1]))
    return np.concatenate(([0.0], np.cumsum(seg)))


def headings(xy: Array) -> Array:
    """Yaw of each point [rad]: direction of the segment that leaves it (last: the one arriving)."""
    d = np.diff(xy[:, :2], axis=0)
    yaw = np.arctan2(d[:, 1], d[:, 0])
    return np.concatenate((yaw, yaw[-1:]))


def resample(xy: Array, spacing: float) -> Array:
    """Points at (at most) ``spacing`` [m] along the polyline, ends kept, with yaw: ``(M, 3)``."""
    if spacing <= 0:
        raise ValueError("spacing must be positive")
    pts = np.asarray(xy, dtype=float)[:, :2]
    keep = np.concatenate(([True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9))
    pts = pts[keep]
    if len(pts) < 2:
        raise ValueError("a polyline needs at least two distinct points")
    s = arc_lengths(pts)
    n = max(int(np.ceil(s[-1] / spacing)), 1)
    t = np.linspace(0.0, s[-1], n + 1)
    out = np.column_stack((np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])))
    return np.column_stack((out, headings(out)))


@dataclass(frozen=True)
class Projection:
    """Where points fall on a polyline (arrays, one entry per point)."""

    segment: NDArray[np.int64]  # index of the segment's first vertex
    arc_length: Array  # [m] along the polyline to the foot point
    lateral: Array  # [m] signed offset, left of the direction of travel positive
    heading: Array  # [rad] polyline direction at the foot point
    distance: Array  # [m] unsigned distance to the polyline


def project(points: Array, polyline: Array) -> Projection:
    """Project ``(K, 2+)`` points onto a ``(N, 2+)`` polyline (vectorised over both)."""
    p = np.atleast_2d(np.asarray(points, dtype=float))[:, :2]
    line = np.asarray(polyline, dtype=float)[:, :2]
    a, b = line[:-1], line[1:]
    ab = b - a
    len2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    ap = p[:, None, :] - a[None, :, :]  # (K, S, 2)
    t = np.clip(np.einsum("ksj,sj->ks", ap, ab) / len2, 0.0, 1.0)
    foot = a[None] + t[..., None] * ab[None]
    d2 = np.sum((p[:, None, :] - foot) ** 2, axis=2)
    seg = np.argmin(d2, axis=1)
    k = np.arange(len(p))
    s0 = arc_lengths(line)
    seg_len = np.sqrt(len2[seg])
    arc = s0[seg] + t[k, seg] * seg_len
    dirx, diry = ab[seg, 0] / seg_len, ab[seg, 1] / seg_len
    rel = p - foot[k, seg]
    lateral = dirx * rel[:, 1] - diry * rel[:, 0]
    return Projection(
        segment=seg.astype(np.int64),
        arc_length=arc,
        lateral=lateral,
        heading=np.arctan2(diry, dirx),
        distance=np.sqrt(d2[k, seg]),
    )


def point_at(polyline: Array, s: Array | float) -> Array:
    """``(x, y, yaw)`` at arc length(s) ``s`` [m] along the polyline (clamped to its ends)."""
    line = np.asarray(polyline, dtype=float)[:, :2]
    sl = arc_lengths(line)
    s_arr = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, sl[-1])
    x = np.interp(s_arr, sl, line[:, 0])
    y = np.interp(s_arr, sl, line[:, 1])
    seg = np.clip(np.searchsorted(sl, s_arr, side="right") - 1, 0, len(line) - 2)
    d = line[seg + 1] - line[seg]
    return np.column_stack((x, y, np.arctan2(d[:, 1], d[:, 0])))
