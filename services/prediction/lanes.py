"""Lane graph built from MapLanes/StopLines: spatial grid association and lane-sequence hypotheses.

Everything here is pure: arrays built once per map, queries vectorised across agents.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from giveway.geometry import arc_lengths, project, wrap_angle
from giveway.schemas.v1 import MapLanes, StopLines

Array = NDArray[np.float64]
HypKey = tuple[str, tuple[int, ...]]  # a hypothesis' identity across cycles: (kind, lanes)


def _clip(a, lo, hi):
    """np.clip without its Python-level dispatch (several microseconds a call on small arrays)."""
    return np.minimum(np.maximum(a, lo), hi)


def wrap_moderate_angle(angle: Array) -> Array:
    """wrap_angle for angles of moderate size (path yaws, differences of wrapped angles):
    floor instead of the float remainder, several times faster on the cycle's arrays."""
    turns = angle + np.pi
    turns /= 2.0 * np.pi
    np.floor(turns, out=turns)
    turns *= 2.0 * np.pi
    return angle - turns


_OFFSET = 1 << 20  # grid indices shifted positive so (ix, iy) packs into one int64


class _CellIndex:
    """Segments listed per grid key (a cell or a block of cells), keys sorted."""

    def __init__(self, keys: NDArray[np.int64], start: NDArray[np.int64], seg: NDArray[np.int64]) -> None:
        self.keys, self.start, self.seg = keys, start, seg
        self.count = np.diff(np.append(start, len(seg)))

    def lookup(
        self, q: NDArray[np.int64], q_agent: NDArray[np.int64]
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(agent, segment) pairs: every segment listed under each query key."""
        pos = np.minimum(self.keys.searchsorted(q), max(len(self.keys) - 1, 0))
        hit = self.keys[pos] == q if len(self.keys) else np.zeros(len(q), bool)
        starts = np.where(hit, self.start[pos], 0)
        counts = np.where(hit, self.count[pos], 0)
        within = np.arange(int(counts.sum())) - (counts.cumsum() - counts).repeat(counts)
        return q_agent.repeat(counts), self.seg[starts.repeat(counts) + within]


def _index(pairs: NDArray[np.int64]) -> _CellIndex:
    """The index of sorted, unique (key, segment) rows."""
    keys, start = np.unique(pairs[:, 0], return_index=True)
    return _CellIndex(keys, start, pairs[:, 1].copy())


class Association(NamedTuple):
    """Agent-to-lane candidates, one row per pair, sorted by agent then by cost."""

    agent: NDArray[np.int64]
    lane: NDArray[np.int64]
    s: Array  # [m] along the lane from its start
    distance: Array  # [m] agent to lane centreline
    heading: Array  # [rad] agent yaw minus lane yaw, wrapped


@dataclass(frozen=True)
class Hypothesis:
    """One lane sequence an agent may follow; the path starts at the first lane's start."""

    kind: str  # forward / left / right / stop
    lanes: tuple[int, ...]
    table: Array  # (n, 5): s [m] from the first lane's start, x [m], y [m], yaw [rad] of the
    # segment leaving the point (unwrapped, so it interpolates), target speed [m/s] there
    stop_s: float  # [m] where a stop mode halts (inf otherwise)
    lane_ids: tuple[str, ...]
    key: HypKey  # identity across cycles: (kind, lanes)

    @property
    def length(self) -> float:
        return float(self.table[-1, 0])


class LaneGraph:
    def __init__(
        self,
        lanes: MapLanes,
        stop_lines: StopLines | None = None,
        *,
        cell: float,
        max_lat_accel: float,
        forward_heading: float,
        branch_heading_distance: float,
    ) -> None:
        self.map_id = lanes.map_id
        self.content_hash = lanes.content_hash
        self.cell = float(cell)
        self._alat = max_lat_accel
        self._fwd = forward_heading
        self._branch_d = branch_heading_distance
        self.ids = [lane.id for lane in lanes.lanes]
        self.index = {lid: i for i, lid in enumerate(self.ids)}
        self.xy: list[Array] = []
        self.s: list[Array] = []
        for lane in lanes.lanes:
            pts = np.asarray(lane.waypoints, dtype=float)[:, :2]
            keep = np.concatenate(([True], np.hypot(*np.diff(pts, axis=0).T) > 1e-6))
            pts = pts[keep]
            if len(pts) < 2:  # a degenerate lane still needs one segment
                pts = np.vstack((pts[:1], pts[:1] + [1e-3, 0.0]))
            self.xy.append(pts)
            self.s.append(arc_lengths(pts))
        self.length = np.array([s[-1] for s in self.s])
        self.speed_limit = np.array([lane.speed_limit for lane in lanes.lanes])
        self.successors = [
            tuple(self.index[s] for s in lane.successors if s in self.index) for lane in lanes.lanes
        ]
        self.stop_s = np.full(len(self.ids), np.inf)
        self.stop_id: dict[int, str] = {}
        if stop_lines is not None:
            for line in stop_lines.stop_lines:
                i = self.index.get(line.lane)
                if i is None:
                    continue
                s = float(project(np.array([[line.pose.x, line.pose.y]]), self.xy[i]).arc_length[0])
                if s < self.stop_s[i]:
                    self.stop_s[i], self.stop_id[i] = s, line.id
        self._build_segments()
        self._build_grid()
        self._seq_cache: dict[tuple[int, int], tuple[Hypothesis, ...]] = {}
        self._hyp_cache: dict[HypKey, Hypothesis] = {}
        self._branch_dyaw = np.array([self._heading_change(i) for i in range(len(self.ids))])
        # A connector entered at a split keeps the split's kind: inside a junction the turn
        # lane still reads as the turn (lanes that split again are judged at their own split).
        self.entry_kind = ["forward"] * len(self.ids)
        for i in range(len(self.ids)):
            for j, kind in self.branch_kinds(i).items():
                if self.entry_kind[j] == "forward" and len(self.successors[j]) <= 1:
                    self.entry_kind[j] = kind

    # -- spatial index ------------------------------------------------------------
    def _build_segments(self) -> None:
        # Collinear runs of waypoints become one segment: association then tests one segment
        # per straight stretch instead of one per metre (the projection is the same).
        a, b, s0 = [], [], []
        for xy, s in zip(self.xy, self.s, strict=True):
            d = np.diff(xy, axis=0)
            yaw = np.arctan2(d[:, 1], d[:, 0])
            corner = np.flatnonzero(np.abs(wrap_angle(np.diff(yaw))) > 1e-9) + 1
            keep = np.concatenate(([0], corner, [len(xy) - 1]))
            a.append(xy[keep[:-1]])
            b.append(xy[keep[1:]])
            s0.append(s[keep[:-1]])
        self.seg_a = np.concatenate(a)
        self.seg_b = np.concatenate(b)
        self.seg_lane = np.concatenate([np.full(len(x), i) for i, x in enumerate(a)]).astype(
            np.int64
        )
        self.seg_s0 = np.concatenate(s0)
        d = self.seg_b - self.seg_a
        self.seg_len = np.hypot(d[:, 0], d[:, 1])
        self.seg_yaw = np.arctan2(d[:, 1], d[:, 0])
        # What association reads of each candidate segment, side by side: one gather of rows
        # fetches them all.
        self._seg_rows = np.column_stack(
            (self.seg_a, d, np.maximum(self.seg_len**2, 1e-12), self.seg_yaw)
        )

    def _cell_key(self, x: Array, y: Array) -> NDArray[np.int64]:
        # Clipped into the grid's index range: far-away agents land in an empty border cell.
        ix = _clip(np.floor(x / self.cell), -_OFFSET, _OFFSET - 1).astype(np.int64) + _OFFSET
        iy = _clip(np.floor(y / self.cell), -_OFFSET, _OFFSET - 1).astype(np.int64) + _OFFSET
        return ix * (2 * _OFFSET) + iy

    def _block_key(self, x: Array, y: Array) -> NDArray[np.int64]:
        """Key of the cell half a cell below and left of each point (clipped like
        ``_cell_key``), for x and y at once; the key is exact in floating point (< 2^42)."""
        ij = _clip(np.floor(np.array((x, y)) / self.cell - 0.5), -_OFFSET - 1, _OFFSET - 1)
        ij += _OFFSET
        return (ij[0] * (2 * _OFFSET) + ij[1]).astype(np.int64)

    def _build_grid(self) -> None:
        # Sample every segment at a quarter cell so that a segment is listed in each cell it
        # crosses (a long diagonal segment may clip a cell's corner between two samples; the
        # 2 x 2 lookup around an agent covers the cells on both sides of such a corner).
        n = np.ceil(self.seg_len / (0.25 * self.cell)).astype(np.int64) + 1
        seg = np.repeat(np.arange(len(n)), n)
        first = np.repeat(np.cumsum(n) - n, n)
        t = (np.arange(len(seg)) - first) / np.maximum(np.repeat(n, n) - 1, 1)
        pts = self.seg_a[seg] + t[:, None] * (self.seg_b[seg] - self.seg_a[seg])
        keys = self._cell_key(pts[:, 0], pts[:, 1])
        pairs = np.unique(np.column_stack((keys, seg)), axis=0)
        self._grid = _index(pairs)
        # The same per 2 x 2 block of cells, keyed by its lower-left cell: the usual lookup
        # (a disk within half a cell) is then one block, each segment in it listed once.
        blocks = np.concatenate([pairs - [dx * 2 * _OFFSET + dy, 0] for dx in (0, 1) for dy in (0, 1)])
        self._blocks = _index(np.unique(blocks, axis=0))

    def nearby_segments(
        self, x: Array, y: Array, max_distance: float
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(agent, segment) pairs, agents in order: every segment in the grid cells that a disk
        of ``max_distance`` [m] around each agent can touch (a segment may come twice when
        the disk spans several cells)."""
        if max_distance <= 0.5 * self.cell:
            # The disk fits in the 2 x 2 cells on the agent's side of its own cell: the block
            # whose lower-left cell is the one half a cell below and left of the agent.
            return self._blocks.lookup(self._block_key(x, y), np.arange(len(x)))
        reach = int(np.ceil(max_distance / self.cell))
        offs = np.arange(-reach, reach + 1)
        dx, dy = np.meshgrid(offs, offs, indexing="ij")
        base = self._cell_key(x, y)
        q = (base[:, None] + (dx.ravel() * 2 * _OFFSET + dy.ravel())[None, :]).ravel()
        return self._grid.lookup(q, np.repeat(np.arange(len(x)), dx.size))

    def associate(
        self,
        x: Array,
        y: Array,
        yaw: Array,
        *,
        max_distance: float,
        max_heading: float,
        max_candidates: int,
    ) -> Association:
        """Candidate lanes of every agent within ``max_distance`` [m] and ``max_heading`` [rad]."""
        x, y, yaw = (np.asarray(v, dtype=float) for v in (x, y, yaw))
        agent, seg = self.nearby_segments(x, y, max_distance)
        ax, ay, dx, dy, len2, seg_yaw = self._seg_rows.take(seg, axis=0).T
        px, py = x.take(agent) - ax, y.take(agent) - ay
        t = _clip((px * dx + py * dy) / len2, 0.0, 1.0)
        px -= t * dx
        py -= t * dy
        dist2 = px * px + py * py
        dyaw = wrap_moderate_angle(yaw.take(agent) - seg_yaw)  # both within [-pi, pi]
        ok = ((dist2 <= max_distance**2) & (np.abs(dyaw) <= max_heading)).nonzero()[0]
        # From here on, index arrays into ``ok`` are sorted and filtered, not the columns.
        dist = np.sqrt(dist2[ok])
        agent_ok, lane_ok = agent[ok], self.seg_lane[seg[ok]]
        cost = dist / max_distance + np.abs(dyaw[ok]) / max_heading
        # The best segment of each (agent, lane), then each agent's lanes best first.
        pair = agent_ok * len(self.ids) + lane_ok
        order = np.lexsort((cost, pair))
        pair = pair[order]
        first = np.ones(len(order), bool)
        first[1:] = pair[1:] != pair[:-1]
        best = order[first]
        best = best[np.lexsort((cost[best], agent_ok[best]))]
        a = agent_ok[best]
        rank = np.arange(len(a)) - a.searchsorted(a, side="left")
        best = best[rank < max_candidates]
        rows = ok[best]
        sg = seg[rows]
        s_along = self.seg_s0[sg] + t[rows] * self.seg_len[sg]
        return Association(agent[rows], self.seg_lane[sg], s_along, dist[best], dyaw[rows])

    # -- hypotheses ----------------------------------------------------------------
    def _heading_change(self, lane: int) -> float:
        """Signed heading change over the first ``branch_heading_distance`` of a lane [rad]."""
        xy, s = self.xy[lane], self.s[lane]
        d = min(self._branch_d, s[-1])
        k = max(int(np.searchsorted(s, d, side="right")) - 1, 0)
        k = min(k, len(s) - 2)
        yaw = np.arctan2(*np.diff(xy[: k + 2], axis=0)[:, ::-1].T)
        return float(np.sum(wrap_angle(np.diff(yaw)))) if len(yaw) > 1 else 0.0

    def heading_change(self, lane: int) -> float:
        """Signed heading change over the first ``branch_heading_distance`` of a lane [rad]
        (left positive): how much it turns, as a branch or as a junction's turning lane."""
        return float(self._branch_dyaw[lane])

    def branch_kinds(self, lane: int) -> dict[int, str]:
        """Kind of each successor of ``lane``: the straightest under the threshold is forward,
        the others left or right of it by their signed heading change."""
        succ = self.successors[lane]
        if len(succ) <= 1:
            return {j: "forward" for j in succ}
        dyaw = self._branch_dyaw[list(succ)]
        straight = int(np.argmin(np.abs(dyaw)))
        has_forward = abs(dyaw[straight]) < self._fwd
        ref = dyaw[straight] if has_forward else float(np.mean(dyaw))
        kinds = {}
        for k, j in enumerate(succ):
            if has_forward and k == straight:
                kinds[j] = "forward"
            else:
                kinds[j] = "left" if dyaw[k] > ref else "right"
        return kinds

    def hypotheses(
        self, lane: int, reach: float, *, bucket: float, max_modes: int
    ) -> tuple[Hypothesis, ...]:
        """Lane sequences from ``lane``'s start reaching ``reach`` [m] (rounded up to ``bucket``),
        breadth first, plus one stop hypothesis per stop line met; at most ``max_modes``."""
        n_bucket = int(np.ceil(max(reach, 1.0) / bucket))
        key = (lane, n_bucket)
        cached = self._seq_cache.get(key)
        if cached is not None:
            return cached
        need = n_bucket * bucket
        done: list[tuple[tuple[int, ...], str]] = []
        frontier: list[tuple[tuple[int, ...], str, float]] = [
            ((lane,), self.entry_kind[lane], float(self.length[lane]))
        ]
        while frontier and len(done) + len(frontier) < max_modes * 4:
            seq, kind, dist = frontier.pop(0)
            succ = self.successors[seq[-1]]
            if dist >= need or not succ or len(seq) >= 64:
                done.append((seq, kind))
                continue
            kinds = self.branch_kinds(seq[-1])
            for j in succ:
                branch = kinds[j] if kind == "forward" else kind
                frontier.append((seq + (j,), branch, dist + float(self.length[j])))
        done.extend((seq, kind) for seq, kind, _ in frontier)
        stops: dict[tuple[int, ...], None] = {}
        for seq, _ in done:
            for k, ln in enumerate(seq):
                if np.isfinite(self.stop_s[ln]):
                    stops.setdefault(seq[: k + 1])
                    break
        hyps = [self._make(seq, kind) for seq, kind in done[:max_modes]]
        room = max_modes - len(hyps)
        hyps += [self._make(seq, "stop") for seq in list(stops)[: max(room, 0)]]
        out = tuple(hyps)
        self._seq_cache[key] = out
        return out

    def _make(self, seq: tuple[int, ...], kind: str) -> Hypothesis:
        hyp = self._hyp_cache.get((kind, seq))
        if hyp is None:
            hyp = self._hyp_cache[(kind, seq)] = self._build(seq, kind)
        return hyp

    def _build(self, seq: tuple[int, ...], kind: str) -> Hypothesis:
        parts = [self.xy[seq[0]]]
        for ln in seq[1:]:
            pts = self.xy[ln]
            parts.append(pts[1:] if np.hypot(*(pts[0] - parts[-1][-1])) < 0.05 else pts)
        xy = np.concatenate(parts)
        s = arc_lengths(xy)
        limits = np.concatenate(
            [np.full(len(p), self.speed_limit[ln]) for p, ln in zip(parts, seq, strict=True)]
        )
        d = np.diff(xy, axis=0)
        seg_yaw = np.arctan2(d[:, 1], d[:, 0])
        yaw = np.unwrap(np.append(seg_yaw, seg_yaw[-1:]))
        turn = np.abs(wrap_angle(np.diff(seg_yaw)))
        v_curve = np.sqrt(self._alat / np.maximum(_curvature(s, yaw[:-1]), 1e-6))
        v_target = np.minimum(limits, v_curve)
        stop_s = np.inf
        if kind == "stop":
            stop_s = float(sum(self.length[ln] for ln in seq[:-1]) + self.stop_s[seq[-1]])
            stop_s = min(stop_s, float(s[-1]))
            v_target = np.where(s >= stop_s - 1e-6, 0.0, v_target)
        # Interior points of straight stretches with one target speed add nothing (every
        # consumer interpolates linearly): dropping them shrinks each cycle's work several times.
        n = len(s)
        bend = np.zeros(n, bool)
        bend[1:-1] = turn > 1e-9
        change = np.zeros(n, bool)
        change[1:] = v_target[1:] != v_target[:-1]
        keep = bend | change
        keep[:-1] |= keep[1:].copy()
        keep[1:] |= bend[:-1] | change[1:]
        keep[0] = keep[-1] = True
        table = np.column_stack((s, xy, yaw, v_target))[keep]
        return Hypothesis(
            kind,
            seq,
            table,
            stop_s,
            self.lane_ids(seq),
            (kind, seq),
        )

    def lane_ids(self, seq: Sequence[int]) -> tuple[str, ...]:
        return tuple(self.ids[i] for i in seq)


CURVE_WINDOW = 5.0  # [m] either side of a point over which its curvature is read
SHORT_SEGMENT = 0.2  # [m] segments shorter than this (lane joints) say nothing of the heading


def _curvature(s: NDArray[np.float64], seg_yaw: NDArray[np.float64]) -> NDArray[np.float64]:
    """Curvature [1/m] at each point of a path with arc lengths ``s`` and unwrapped segment
    headings ``seg_yaw``: the heading change over ``CURVE_WINDOW`` either side, divided by
    the length it is read over. A point-wise turn / spacing makes a lane joint (a few
    centimetres of segment at an odd angle) a hairpin, and a ring car at 8 m/s would be
    expected to crawl there."""
    ds = np.diff(s)
    keep = ds > SHORT_SEGMENT
    if not keep.any():
        return np.zeros(len(s))
    mid = 0.5 * (s[:-1] + s[1:])[keep]
    heading = seg_yaw[keep]
    lo = np.maximum(s - CURVE_WINDOW, s[0])
    hi = np.minimum(s + CURVE_WINDOW, s[-1])
    change = np.abs(np.interp(hi, mid, heading) - np.interp(lo, mid, heading))
    return change / np.maximum(hi - lo, 1e-6)
