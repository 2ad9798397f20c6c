"""The pose fit: each mode's agent projected onto its path near the association's arc
length, which gives the filter the agent's position along the path and its distance and
heading difference to it."""

import numpy as np
from numpy.typing import NDArray

from giveway.services.prediction.arrays import Array, clip
from giveway.services.prediction.lanes import wrap_moderate_angle
from giveway.services.prediction.path_tables import PathBatch

# [m] behind and ahead of the associated position where the agent is looked for on a path:
# keeps a ring path that comes back near its start from matching the wrong lap.
POSE_WINDOW = (5.0, 25.0)


def fit_pose(
    batch: PathBatch, x: Array, y: Array, yaw: Array, *, window: tuple[float, float]
) -> tuple[Array, Array, Array, NDArray[np.int64]]:
    """Project each mode's agent onto its path near ``batch.s0``: (s [m], distance [m], yaw
    difference [rad], segment's first row) per mode. Only the segments overlapping the
    window are looked at."""
    paths = batch.paths
    M = len(batch.count)
    gs = paths.gs
    last_seg = batch.first + batch.count - 2
    at = batch.base + batch.s0
    k_lo = gs.searchsorted(at - window[0], side="left") - 1
    k_hi = gs.searchsorted(at + window[1], side="right") - 1
    k_lo = clip(k_lo, batch.first, last_seg)
    k_hi = clip(k_hi, k_lo, last_seg)
    n = k_hi - k_lo + 1
    start = n.cumsum() - n
    mode = np.arange(M).repeat(n)
    seg = np.arange(int(n.sum())) + (k_lo - start).repeat(n)
    ax, ay, dx, dy, len2 = paths.segments.take(seg, axis=0).T
    px, py = x.take(mode) - ax, y.take(mode) - ay
    t = px * dx
    t += py * dy
    t /= len2
    clip(t, 0.0, 1.0, out=t)
    px -= t * dx
    py -= t * dy
    d2 = px * px
    d2 += py * py  # squared distances: the root only for each mode's best
    # First segment of each mode reaching the mode's minimum distance.
    hits = (d2 == np.minimum.reduceat(d2, start).repeat(n)).nonzero()[0]
    best = hits[hits.searchsorted(start)]
    k = seg[best]
    s = paths.columns[0][k] + t[best] * paths.ds[k]
    dyaw = wrap_moderate_angle(yaw - paths.yaw[k])
    return s, np.sqrt(d2[best]), dyaw, k
