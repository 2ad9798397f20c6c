"""The path tables: every hypothesis' path the predictor has met, laid side by side in one
table, with what the pose fit, the expected speeds and the trajectories need of each row and
each path's speed profile computed once, when the path is first met."""

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from itertools import chain
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from giveway.services.prediction.arrays import Array
from giveway.services.prediction.lanes import HypKey, Hypothesis

if TYPE_CHECKING:
    from giveway.services.prediction.hypotheses import HypothesisSets


@dataclass
class PathBatch:
    """Every lane mode of one cycle, row-major by agent: index arrays into ``paths``, which
    holds the path of every hypothesis the predictor has met. ``s0`` starts as the
    association's and is replaced by the pose fit's."""

    sets: "HypothesisSets"
    variants: list[int]  # each lane agent's variant, in order
    paths: "PathTables"
    first: NDArray[np.int64]  # (M,) first row of each mode
    count: NDArray[np.int64]  # (M,) rows of each mode
    length: Array  # (M,) [m] path length
    stop_s: Array  # (M,) [m] where a stop mode halts (inf otherwise)
    s0: Array  # (M,) [m] agent's position along the path
    base: Array  # (M,) [m] offsets that lay the paths side by side on one axis, 1 m apart
    row: NDArray[np.int64] | None = None  # (M,) the pose fit's segment (its first row)
    cell: NDArray[np.int64] | None = None  # (M,) each mode's cell in the filter's (L, H) tables
    pos: NDArray[np.int64] | None = None  # (M,) each mode's place in HypothesisSets' columns
    agent: NDArray[np.int64] | None = None  # (M,) each mode's agent in the cycle's input order

    @cached_property
    def hyps(self) -> list[Hypothesis]:
        """Each mode's Hypothesis (the reference walks their own tables; the core needs none)."""
        return list(chain.from_iterable(map(self.sets.hyps.__getitem__, self.variants)))


class PathTables:
    """Every hypothesis met so far laid side by side in one table, so that a cycle's modes are
    index arrays into it instead of a fresh concatenation of their paths. Per row: the
    Hypothesis.table columns, the arc length on the common axis, and what the pose fit and
    the trajectories need of the segment to the next row (fixed, so computed once); per
    path, its speed profile's segments (profile_segments), side by side too."""

    def __init__(self, comfort_decel: float) -> None:
        self.comfort_decel = comfort_decel
        self.row: dict[HypKey, int] = {}
        self.table = np.zeros((0, 5))
        self.speed_bound = np.zeros(0)
        self.slowest_ahead = np.zeros(0)  # the least target speed at or after each point [m/s]
        # The trajectories' speed profile walks these instead of the rows (see profile_segments).
        self.profile = np.zeros((0, 5))  # per profile segment: see profile_segments
        self.profile_end = np.zeros(0)  # [m] each profile segment's end on the common axis
        self.profile_segment = np.zeros(0, np.int64)  # per row: the profile segment its segment is in
        self.profile_last = np.zeros(0, np.int64)  # per row: its path's last profile segment
        self.first = np.zeros(0, np.int64)
        self.count = np.zeros(0, np.int64)
        self.length = np.zeros(0)
        self.stop_s = np.zeros(0)
        self.base = np.zeros(0)
        self._derive()

    def rows(self, hyps: Sequence[Hypothesis]) -> NDArray[np.int64]:
        """Index of each hypothesis in the tables, adding those not met before."""
        new: dict[HypKey, Hypothesis] = {}
        for h in hyps:
            if h.key not in self.row:
                new.setdefault(h.key, h)
        if new:
            self._add(list(new.values()))
        return np.array([self.row[h.key] for h in hyps], np.int64)

    def _add(self, hyps: list[Hypothesis]) -> None:
        tables = [h.table for h in hyps]
        count = np.fromiter(map(len, tables), np.int64, len(tables))
        table = np.concatenate(tables)
        first = np.cumsum(count) - count
        length = table[first + count - 1, 0].copy()
        end = self.base[-1] + self.length[-1] + 1.0 if len(self.base) else 0.0
        base = end + np.cumsum(length + 1.0) - (length + 1.0)
        for k, h in enumerate(hyps):
            self.row[h.key] = len(self.count) + k
        self.first = np.concatenate((self.first, first + len(self.table)))
        self.table = np.concatenate((self.table, table))
        self.count = np.concatenate((self.count, count))
        self.length = np.concatenate((self.length, length))
        self.stop_s = np.concatenate((self.stop_s, [h.stop_s for h in hyps]))
        self.base = np.concatenate((self.base, base))
        bounds = list(map(self._speed_bound, tables))
        self.speed_bound = np.concatenate([self.speed_bound, *bounds])
        self.slowest_ahead = np.concatenate(
            [self.slowest_ahead, *(np.minimum.accumulate(t[::-1, 4])[::-1] for t in tables)]
        )
        profiles, of_row = zip(
            *(profile_segments(t, b, self.comfort_decel) for t, b in zip(tables, bounds, strict=True)),
            strict=True,
        )
        n_profile = np.fromiter(map(len, profiles), np.int64, len(profiles))
        offset = len(self.profile) + np.cumsum(n_profile) - n_profile
        profile = np.concatenate(profiles)
        self.profile = np.concatenate((self.profile, profile))
        self.profile_end = np.concatenate((self.profile_end, profile[:, 1] + base.repeat(n_profile)))
        self.profile_segment = np.concatenate(
            (self.profile_segment, *(o + k for o, k in zip(of_row, offset.tolist(), strict=True)))
        )
        self.profile_last = np.concatenate((self.profile_last, (offset + n_profile - 1).repeat(count)))
        self._derive()

    def _speed_bound(self, table: Array) -> Array:
        """Per point of a path: the least, over it and the points after it, of v_target^2 +
        2 comfort_decel s [m^2/s^2]. A driver at s0 before them all can be going at most
        sqrt(that - 2 comfort_decel s0) to brake comfortably to each one's target speed."""
        bound = table[:, 4] ** 2 + 2.0 * self.comfort_decel * table[:, 0]
        return np.minimum.accumulate(bound[::-1])[::-1]

    def _derive(self) -> None:
        table = self.table
        n = len(table)
        self.columns = np.ascontiguousarray(table.T)  # each contiguous: cheap gathers
        self.gs = table[:, 0] + np.repeat(self.base, self.count)  # [m] on the common axis
        # Tables whose rows are fetched together, one gather per row instead of one per
        # column. The segment to the next row (the gap rows between paths are never used:
        # queries stay on their own path): x, y of its start, its x/y extent and squared
        # length; its length along s and its yaw apart.
        steps = np.zeros((3, n))
        steps[:, :-1] = np.diff(self.columns[:3], axis=1)
        ds, dx, dy = steps
        len2 = np.maximum(dx * dx + dy * dy, 1e-12)
        self.segments = np.column_stack((self.columns[1], self.columns[2], dx, dy, len2))
        self.ds, self.yaw = ds, np.arctan2(dy, dx)
        # Each path's yaws shifted by whole turns to start at or above -pi: then the yaw of any
        # point on a path that stays below pi needs no wrapping (``wraps`` marks the rows of the
        # others, that turn through pi or start at pi, as a path heading west does).
        yaw = table[:, 3].copy()
        if n:
            turns = np.ceil((-np.pi - np.minimum.reduceat(yaw, self.first)) / (2.0 * np.pi))
            yaw += np.repeat(2.0 * np.pi * turns, self.count)
            self.wraps = np.repeat(np.maximum.reduceat(yaw, self.first) >= np.pi, self.count)
        else:
            self.wraps = np.zeros(0, bool)
        # What trajectories interpolate over the common axis, both in one complex np.interp:
        # the row index (its fraction places the point on the row's segment) and the shifted
        # yaw.
        self.knots = np.arange(n) + 1j * yaw

    def batch(
        self, sets: "HypothesisSets", variants: list[int], rows: NDArray[np.int64], s0: Array
    ) -> PathBatch:
        return PathBatch(
            sets,
            variants,
            self,
            self.first[rows],
            self.count[rows],
            self.length[rows],
            self.stop_s[rows],
            s0,
            self.base[rows],
        )


def profile_segments(table: Array, bound: Array, decel: float) -> tuple[Array, NDArray[np.int64]]:
    """A path's rows merged into the segments of its speed profile, and the one each row's
    segment (to the next row) lies in (the last row: the last one). Per segment: s [m] at its start and end, its
    speed bound B [m^2/s^2], and the bound's speed sqrt(B - 2 decel s) [m/s] at its start and
    end. Between rows the profile is min(v0, sqrt(B - 2 decel s)) with B the next row's bound;
    ``bound`` (PathTables' speed_bound of the path) is a running minimum from the back, so it
    stays the same over the runs of rows that bind nothing (straights, the approach to a
    curve) and their segments merge into one with the same formula."""
    n = len(table)
    knot = np.ones(n, bool)  # a row where the bound of the segment ending there changes
    knot[1:-1] = bound[1:-1] != bound[2:]
    rows = knot.nonzero()[0]
    start, end, b = table[rows[:-1], 0], table[rows[1:], 0], bound[rows[1:]]
    # B - 2 decel s >= the target speed squared of the row B comes from: >= 0 but for rounding
    v_start = np.sqrt(np.maximum(b - 2.0 * decel * start, 0.0))
    v_end = np.sqrt(np.maximum(b - 2.0 * decel * end, 0.0))
    of_row = np.minimum(np.cumsum(knot) - 1, len(rows) - 2)
    return np.column_stack((start, end, b, v_start, v_end)), of_row
