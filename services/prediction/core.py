"""Functional core of the prediction service: lane hypotheses, a particle filter per track,
timed trajectories per mode. No Zenoh, no clock: ``now`` is the ObjectList stamp.

Particles of all tracks live in ``(agents, particles)`` arrays so that one cycle is a
handful of numpy calls whatever the number of agents. Each particle carries a
hypothesis index, a speed and an acceleration. Prediction relaxes the particle's
speed towards what a driver following its hypothesis would do at this point
(curve speeds, stop lines), plus process noise; weighting multiplies Gaussian
consistencies of the observed pose and heading with the hypothesis' lane, and of
the observed speed and acceleration with the particle (OpenPlanner weighs the same
cues, as a weighted sum; a product is the Bayes update of independent cues).
Resampling is systematic. filterpy's ``systematic_resample`` draws its offset from
the global ``np.random``, which would make runs depend on process-wide state and
forces one call per track, so the core reimplements the same scheme vectorised
with the offsets drawn from its own seeded ``numpy.random.Generator``;
``reference.py`` calls filterpy itself with those same offsets.

Per-agent Python work is kept off the cycle: an agent's hypotheses are one integer (a
variant in ``HypothesisSets``, looked up only when its candidate lanes or reach change),
tracks live in slot-indexed arrays (``_Tracks``), every path met sits in one side-by-side
table (``PathTables``), and the result tuples are built by ``map`` over zipped columns.
"""

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache, cached_property
from itertools import chain, repeat
from operator import attrgetter
from statistics import NormalDist
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from giveway.geometry import wrap_angle
from giveway.schemas.v1 import MapLanes, StopLines, TrackedObject
from giveway.services.prediction.lanes import Association, Hypothesis, LaneGraph, wrap_moderate_angle
from giveway.services.prediction.params import PredictionParams
from giveway.services.prediction.signals import SIDE, SignalEvidence

Array = NDArray[np.float64]


def _clip(a, lo, hi, out=None):
    """np.clip without its Python-level dispatch (several microseconds a call on small arrays)."""
    return np.minimum(np.maximum(a, lo, out=out), hi, out=out)


def _scaled_square(a: Array, scale: float) -> Array:
    """(a / scale) ** 2, in place."""
    a /= scale
    a *= a
    return a


HypKey = tuple[str, tuple[int, ...]]


class ModePrediction(NamedTuple):
    kind: str
    probability: float
    lane_ids: tuple[str, ...]
    trajectory: Array  # (n, 5): t [s] from the stamp, x [m], y [m], yaw [rad], v [m/s]


class AgentPrediction(NamedTuple):
    track_id: int
    index: int  # position of the agent in the input list
    lane_ids: tuple[str, ...]
    modes: tuple[ModePrediction, ...]


@dataclass(frozen=True)
class CycleResult:
    agents: list[AgentPrediction]
    rejected: list[tuple[int, str]]  # (input index, reason)


@dataclass
class Draws:
    """The random numbers of one cycle's filter, drawn in one fixed order (shared with the
    reference). Only the tracks whose hypotheses changed draw more, after these: a row of
    uniforms each, for the compatible hypothesis each particle moves to.

    The normals come from the 2^16-level quantile table of the standard normal indexed by
    16 random bits each: a fifth of the cost of exact draws (numpy's ziggurat, ~10 ns a
    number here), and as good as normal for process noise (steps of < 1e-4 sigma near 0,
    tails cut at 4.3 sigma, beyond which a normal falls once in 65,536 draws)."""

    rejuvenate: Array  # (L, P) uniform: is the particle re-drawn
    hyp: Array  # (L, P) uniform: hypothesis of a re-drawn or new particle
    speed: Array  # (L, P) standard normal
    accel: Array  # (L, P) standard normal
    resample: Array  # (L,) uniform offsets of systematic resampling


_NORMAL_BITS = 16


@cache
def normal_quantiles() -> Array:
    """The standard normal's quantiles at the midpoints of 2^16 equal steps of probability."""
    levels = 1 << _NORMAL_BITS
    inv_cdf = NormalDist().inv_cdf
    table = np.array([inv_cdf((k + 0.5) / levels) for k in range(levels)])
    table.flags.writeable = False  # one table for every predictor of the process
    return table


@dataclass
class FilterInput:
    """Per lane-following agent (row) and hypothesis (column, padded to the widest row)."""

    n_hyp: NDArray[np.int64]  # (L,)
    lik: Array  # (L, H) pose x heading consistency of each hypothesis
    v_exp: Array  # (L, H) [m/s] speed a driver on that hypothesis has here
    v_obs: Array  # (L,)
    a_obs: Array  # (L,)
    has_a: NDArray[np.bool_]  # (L,) acceleration observed (track seen before)
    dt: Array  # (L,) [s] since the track's previous observation
    hyp: NDArray[np.int64]  # (L, P)
    pv: Array  # (L, P)
    pa: Array  # (L, P)


@dataclass
class FilterOutput:
    probs: Array  # (L, H) weight share of each hypothesis
    v_mode: Array  # (L, H) [m/s] weighted mean particle speed per hypothesis
    hyp: NDArray[np.int64] = field(repr=False)
    pv: Array = field(repr=False)
    pa: Array = field(repr=False)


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


def _compatible(old: HypKey, new: HypKey) -> bool:
    """Same future seen from a later (or earlier) lane: sequences agree where they overlap."""
    if (old[0] == "stop") != (new[0] == "stop"):
        return False
    a, b = old[1], new[1]
    if b[0] in a:
        a = a[a.index(b[0]) :]
    elif a[0] in b:
        b = b[b.index(a[0]) :]
    else:
        return False
    m = min(len(a), len(b))
    return a[:m] == b[:m]


def remap_table(
    old: Sequence[HypKey], new: Sequence[HypKey]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """For each old hypothesis, the new ones compatible with it (padded) and how many."""
    table = np.zeros((len(old), len(new)), np.int64)
    count = np.zeros(len(old), np.int64)
    for i, ko in enumerate(old):
        cands = [j for j, kn in enumerate(new) if _compatible(ko, kn)]
        table[i, : len(cands)] = cands
        count[i] = len(cands)
    return table, count


_REMAP_CACHE_LIMIT = 20_000


class _Column:
    """An append-only array that grows by doubling: a table that gains rows now and then and is
    read every cycle. ``data`` may hold unused rows past ``n``; readers index it directly."""

    def __init__(self, dtype: type) -> None:
        self.data = np.zeros(16, dtype)
        self.n = 0

    def extend(self, values) -> None:
        if self.data.dtype == object:  # one value a cell, a tuple too
            cells = np.empty(len(values), object)
            for k, value in enumerate(values):
                cells[k] = value
            values = cells
        values = np.asarray(values, self.data.dtype)
        end = self.n + len(values)
        if end > len(self.data):
            bigger = np.zeros(max(end, 2 * len(self.data)), self.data.dtype)
            bigger[: self.n] = self.data[: self.n]
            self.data = bigger
        self.data[self.n : end] = values
        self.n = end


class _Remaps:
    """Every remap_table met, flattened into one column: per (old, new) keyset pair, how many new
    hypotheses each old one is compatible with, then the padded table row after row. The
    particles of all tracks whose keyset changed then move with one gather, whatever their
    pairs, instead of a padded table assembled per cycle."""

    def __init__(self, keysets: list[tuple[HypKey, ...]]) -> None:
        self.keysets = keysets  # HypothesisSets.keysets, which grows
        self.flat = _Column(np.int64)
        self.at: dict[tuple[int, int], tuple[int, int, int]] = {}  # counts' and table's offsets, width

    def bound(self) -> None:
        """Forget every pair once there are very many (call before a cycle's locate calls)."""
        if len(self.at) > _REMAP_CACHE_LIMIT:
            self.at.clear()
            self.flat = _Column(np.int64)

    def locate(self, old: int, new: int) -> tuple[int, int, int]:
        where = self.at.get((old, new))
        if where is None:
            table, count = remap_table(self.keysets[old], self.keysets[new])
            n = self.flat.n
            where = self.at[(old, new)] = (n, n + len(count), table.shape[1])
            self.flat.extend(count)
            self.flat.extend(table.ravel())
        return where

    def move(
        self,
        where: list[tuple[int, int, int]],
        n_new: NDArray[np.int64],
        hyp: NDArray[np.int64],
        u: Array,
    ) -> NDArray[np.int64]:
        """Move the particles of several tracks (rows of ``hyp``, their pairs located in
        ``where``) to a new hypothesis compatible with their old one (uniformly among several,
        e.g. when a split enters the horizon); particles with none go anywhere."""
        counts, tables, width = np.array(where, np.int64).T[:, :, None]
        flat = self.flat.data
        c = flat.take(counts + hyp)
        pick = np.minimum((u * np.maximum(c, 1)).astype(np.int64), np.maximum(c - 1, 0))
        moved = flat.take(tables + hyp * width + pick)
        none = c == 0
        if none.any():
            anywhere = np.minimum((u * n_new[:, None]).astype(np.int64), n_new[:, None] - 1)
            moved = np.where(none, anywhere, moved)
        return moved


class _Combination(NamedTuple):
    """The hypotheses of every agent with one set of candidate lanes and reach buckets."""

    hyps: list[Hypothesis]
    cand: NDArray[np.int64]  # candidate (rank among the agent's lanes) each hypothesis starts on
    stop_s: Array | None  # [m] per hypothesis, None without stop modes


class HypothesisSets:
    """Every agent's hypotheses as one integer, its variant: the hypotheses of its combination
    (candidate lanes and reach buckets) less the stop modes whose line it has passed. Both are
    built once and looked up by id afterwards, and every variant's modes sit side by side in
    flat columns, so a cycle gathers its modes with index arrays instead of per-agent lists.
    Variants with the same hypothesis keys share a keyset id: particles refer to positions in
    a keyset and move between keysets only when it changes."""

    def __init__(self, graph: LaneGraph | None, params: PredictionParams, paths: PathTables) -> None:
        self.graph, self.params, self.paths = graph, params, paths
        self._combo_ids: dict[tuple[tuple[int, ...], tuple[int, ...]], int] = {}
        self._combos: list[_Combination] = []
        # Per combination: its variant before any stop line is passed, has it stop modes.
        self.base, self.has_stop = _Column(np.int64), _Column(bool)
        self._variant_ids: dict[tuple[int, bytes], int] = {}
        self._keyset_ids: dict[tuple[HypKey, ...], int] = {}
        self.keysets: list[tuple[HypKey, ...]] = []
        # Per variant: its hypotheses, the agent's candidate lane ids.
        self.hyps: list[tuple[Hypothesis, ...]] = []
        self.agent_lanes: list[tuple[str, ...]] = []
        self.start, self.count, self.keyset = _Column(np.int64), _Column(np.int64), _Column(np.int64)
        # Per mode of every variant: row in the path tables, candidate it starts on, kind and
        # lane ids (objects, gathered for the results like the rest).
        self.rows, self.cand = _Column(np.int64), _Column(np.int64)
        self.kind, self.lane_ids = _Column(object), _Column(object)
        self.empty = self._add_variant([], np.zeros(0, np.int64), ())

    def combination(self, lanes: tuple[int, ...], buckets: tuple[int, ...]) -> int:
        key = (lanes, buckets)
        cid = self._combo_ids.get(key)
        if cid is None:
            cid = self._combo_ids[key] = self._combine(lanes, buckets)
        return cid

    def variant(self, combo: int, keep: NDArray[np.bool_]) -> int:
        """The variant of ``combo`` keeping the hypotheses marked in ``keep``."""
        key = (combo, keep.tobytes())
        vid = self._variant_ids.get(key)
        if vid is None:
            c = self._combos[combo]
            hyps = [h for h, kp in zip(c.hyps, keep.tolist(), strict=True) if kp]
            lanes = self.agent_lanes[self.base.data[combo]]
            vid = self._variant_ids[key] = self._add_variant(hyps, c.cand[keep], lanes)
        return vid

    def narrowed(
        self, combo: NDArray[np.int64], assoc_s: Array, first: NDArray[np.int64]
    ) -> NDArray[np.int64]:
        """Variant of each agent: its combination less the stop modes whose line it has passed
        (seen from the candidate lane each starts on); ``first``: each agent's first
        association row."""
        vid = self.base.data[combo]
        for k in self.has_stop.data[combo].nonzero()[0].tolist():
            c = self._combos[combo[k]]
            keep = ~(c.stop_s < assoc_s[c.cand + first[k]] - 1.0)
            if not keep.all():
                vid[k] = self.variant(int(combo[k]), keep)
        return vid

    def _combine(self, lanes: tuple[int, ...], buckets: tuple[int, ...]) -> int:
        """Hypotheses of an agent whose candidate lanes (best first) and reach buckets are
        given: each future once, from the best candidate lane that yields it."""
        p = self.params
        found: dict[HypKey, tuple[Hypothesis, int]] = {}
        for c, (lane, nb) in enumerate(zip(lanes, buckets, strict=True)):
            for h in self.graph.hypotheses(
                lane, nb * p.distance_bucket, bucket=p.distance_bucket, max_modes=p.max_modes
            ):
                # The same future seen from an overlapping lane (junction entry) is one mode.
                if not any(_compatible(f, h.key) for f in found):
                    found[h.key] = (h, c)
        items = list(found.values())[: p.max_modes]
        hyps = [h for h, _ in items]
        cand = np.array([c for _, c in items], np.int64)
        stops = any(h.kind == "stop" for h in hyps)
        stop_s = np.array([h.stop_s for h in hyps]) if stops else None
        variant = self._add_variant(hyps, cand, self.graph.lane_ids(lanes))
        self._combos.append(_Combination(hyps, cand, stop_s))
        self.base.extend([variant])
        self.has_stop.extend([stops])
        return len(self._combos) - 1

    def _add_variant(self, hyps: list[Hypothesis], cand: NDArray[np.int64], lanes: tuple[str, ...]) -> int:
        keys = tuple(h.key for h in hyps)
        keyset = self._keyset_ids.get(keys)
        if keyset is None:
            keyset = self._keyset_ids[keys] = len(self.keysets)
            self.keysets.append(keys)
        self.hyps.append(tuple(hyps))
        self.agent_lanes.append(lanes)
        self.start.extend([self.rows.n])
        self.count.extend([len(hyps)])
        self.keyset.extend([keyset])
        self.rows.extend(self.paths.rows(hyps))
        self.cand.extend(cand)
        self.kind.extend([h.kind for h in hyps])
        self.lane_ids.extend([h.lane_ids for h in hyps])
        return len(self.hyps) - 1


class TrackState(NamedTuple):
    """One track's filter as ``Predictor.tracks`` shows it (the particle arrays are views of
    the live state); no particles while it has no lane."""

    stamp: float
    v: float  # [m/s] last observed
    yaw: float  # [rad] last observed
    hyp: NDArray[np.int64] | None
    pv: Array | None
    pa: Array | None


class _Tracks:
    """Every track's state in arrays indexed by a slot, so that a cycle reads and writes all
    its tracks with one gather or scatter per field, not per-track Python objects."""

    def __init__(self, particles: int, candidates: int) -> None:
        self.slot: dict[int, int] = {}
        self._free: list[int] = []
        self.id = np.zeros(0, np.int64)  # -1 and stamp inf: a free slot
        self.stamp, self.v, self.yaw = np.zeros(0), np.zeros(0), np.zeros(0)
        self.keyset = np.zeros(0, np.int64)  # the particles' keyset, -1 without particles
        self.hyp = np.zeros((0, particles), np.int64)
        self.pv, self.pa = np.zeros((0, particles)), np.zeros((0, particles))
        # What the last cycle's combination was computed from: candidate lanes then their
        # reach buckets, -1 padded; combo -1 when none was.
        self.signature = np.zeros((0, 2 * candidates), np.int64)
        self.combo = np.zeros(0, np.int64)

    def expire(self, now: float, timeout: float) -> None:
        gone = (~(now - self.stamp <= timeout)).nonzero()[0]  # a free slot's stamp is inf
        if len(gone):
            for s in gone.tolist():
                del self.slot[int(self.id[s])]
                self._free.append(s)
            self.id[gone], self.stamp[gone] = -1, np.inf

    def slots(self, ids: list[int], now: float) -> NDArray[np.int64]:
        """Each track's slot; a new track reads as one last seen ``now`` at rest."""
        slot = np.fromiter(map(self.slot.get, ids, repeat(-1)), np.int64, len(ids))
        new = (slot < 0).nonzero()[0]
        if len(new):
            while len(self._free) < len(new):
                self._grow()
            got = [self._free.pop() for _ in range(len(new))]
            for k, s in zip(new.tolist(), got, strict=True):
                self.slot[ids[k]] = s
            slot[new] = got
            self.id[got] = [ids[k] for k in new.tolist()]
            self.stamp[got], self.v[got], self.yaw[got] = now, 0.0, 0.0
            self.keyset[got], self.combo[got] = -1, -1
        return slot

    def _grow(self) -> None:
        old = len(self.id)
        add = max(old, 64)

        def more(a: np.ndarray) -> np.ndarray:
            return np.concatenate((a, np.zeros((add, *a.shape[1:]), a.dtype)))

        self.id = np.concatenate((self.id, np.full(add, -1, np.int64)))
        self.stamp = np.concatenate((self.stamp, np.full(add, np.inf)))
        self.v, self.yaw = more(self.v), more(self.yaw)
        self.keyset, self.combo = more(self.keyset), more(self.combo)
        self.hyp, self.pv, self.pa = more(self.hyp), more(self.pv), more(self.pa)
        self.signature = more(self.signature)
        self._free.extend(range(old + add - 1, old - 1, -1))  # lowest slot first

    def state(self, track_id: int) -> TrackState:
        s = self.slot[track_id]
        has = self.keyset[s] >= 0
        return TrackState(
            float(self.stamp[s]),
            float(self.v[s]),
            float(self.yaw[s]),
            self.hyp[s] if has else None,
            self.pv[s] if has else None,
            self.pa[s] if has else None,
        )


class TrackView(Mapping[int, TrackState]):
    """Read-only view of the predictor's tracks by track id."""

    def __init__(self, tracks: _Tracks) -> None:
        self._tracks = tracks

    def __getitem__(self, track_id: int) -> TrackState:
        return self._tracks.state(track_id)

    def __iter__(self) -> Iterator[int]:
        return iter(self._tracks.slot)

    def __len__(self) -> int:
        return len(self._tracks.slot)


def _tuples(cls: type, columns: Iterator[tuple]) -> Iterator:
    """``cls`` (a NamedTuple) of each row of ``columns``, built in C: tuple.__new__ skips the
    class's Python-level __new__, and map() builds a cycle's hundreds without a Python loop."""
    return map(tuple.__new__, repeat(cls), columns)


_fields = attrgetter("track_id", "turn_signal", "x", "y", "yaw", "v")


def _without(
    results: list[AgentPrediction], bad: set[int], valid: list[int], rejected: list[tuple[int, str]]
) -> CycleResult:
    """The cycle's result less the agents in ``bad``: extreme but finite inputs (coordinates
    near 1e308) can overflow, and such an agent is rejected instead."""
    agents = []
    for k, agent in enumerate(results):
        if k in bad:
            rejected.append((valid[k], f"track {agent.track_id}: prediction overflows (extreme values)"))
        else:
            agents.append(agent)
    return CycleResult(agents, rejected)


def _admit(
    objects: Sequence[TrackedObject],
) -> tuple[list[int], list[int], Array, list[int], list[tuple[int, str]]]:
    """Track ids, input indices, (x, y, yaw, v) rows and indicator sides (SIDE, 0: none) of
    the agents to predict, and the (index, reason) of those rejected: non-finite values, a
    track id seen twice."""
    rejected: list[tuple[int, str]] = []
    if not objects:
        return [], [], np.zeros((0, 4)), [], rejected
    # One pass of attribute reads (pydantic fields go through BaseModel's __getattr__ hook).
    ids, signals, *columns = zip(*map(_fields, objects), strict=True)
    ids, cols = list(ids), np.array(columns, float).T
    sides = [SIDE.get(s, 0) for s in signals]
    if np.isfinite(cols).all() and len(set(ids)) == len(ids):
        return ids, list(range(len(ids))), cols, sides, rejected  # the usual list: no copies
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
    return [ids[i] for i in valid], valid, cols[valid], [sides[i] for i in valid], rejected


class Predictor:
    """Stateful across cycles (tracks and their particles); pure given its inputs and seed."""

    def __init__(self, params: PredictionParams, graph: LaneGraph | None = None) -> None:
        self.params = params
        self._normal = normal_quantiles()
        self.t = np.arange(params.points) * params.time_step
        self.set_map(graph)

    def set_map(self, graph: LaneGraph | None) -> None:
        """New lanes invalidate every hypothesis; tracks restart their filters, and so does
        the random stream: what a map's traffic gets does not depend on the maps before it."""
        self.graph = graph
        self.reset()
        self._paths = PathTables(self.params.comfort_decel)
        self.sets = HypothesisSets(graph, self.params, self._paths)
        self._remaps = _Remaps(self.sets.keysets)
        p = self.params
        self._signals = (
            SignalEvidence(graph, p.forward_heading, p.signal_lookahead, p.signal_mismatch)
            if graph is not None and p.signal_mismatch < 1.0
            else None
        )

    def reset(self) -> None:
        """Every track restarts its filter and the random stream restarts, the map and its
        caches kept: for a source whose time restarted (a simulator run again from t = 0),
        whose tracks of before would otherwise never expire (their stamps lie ahead)."""
        self.rng = np.random.default_rng(self.params.seed)
        self._tracks = _Tracks(self.params.particles, self.params.max_candidate_lanes)

    @property
    def tracks(self) -> TrackView:
        return TrackView(self._tracks)

    # -- the cycle -----------------------------------------------------------------
    def step(self, objects: Sequence[TrackedObject], now: float) -> CycleResult:
        p = self.params
        ids, valid, cols, sides, rejected = _admit(objects)
        tracks = self._tracks
        tracks.expire(now, p.track_timeout)
        if not tracks.slot:
            # An empty scene restarts the random stream, as a new map does: what a scene's
            # traffic gets does not depend on the scenes before it (nor on how long ago).
            self.rng = np.random.default_rng(p.seed)
        slots = tracks.slots(ids, now)
        x, y, raw_yaw, v = np.ascontiguousarray(cols.T)
        yaw = wrap_angle(raw_yaw)  # any finite yaw is legal on the wire; differences must stay finite
        dt = now - tracks.stamp[slots]
        seen = dt > 1e-6  # dt = 0 marks a new track
        safe_dt = np.where(seen, dt, 1.0)
        a_obs = np.where(seen, (v - tracks.v[slots]) / safe_dt, 0.0)

        vid, assoc_s, first = self._hypotheses(x, y, yaw, v, slots)
        n_hyp = self.sets.count.data[vid]
        at = (n_hyp > 0).nonzero()[0]  # lane-following agents
        L, P = len(at), p.particles
        # Generator fills arrays in order, so one call per distribution draws the same numbers
        # as one call per field.
        u = self.rng.random((2, L, P))
        z = self._normal.take(self.rng.integers(0, 1 << _NORMAL_BITS, (2, L, P), dtype=np.uint16))
        draws = Draws(u[0], u[1], z[0], z[1], self.rng.random(L))

        results: list[AgentPrediction | None] = [None] * len(ids)
        bad: list[int] = []  # agents whose prediction overflowed
        keysets = np.full(len(ids), -1, np.int64)  # -1: no particles (constant velocity)
        if L:
            var, sl = vid[at], slots[at]
            signals = [sides[k] for k in at.tolist()]
            fin, batch = self._filter_input(
                at, var, sl, assoc_s, first, x, y, yaw, v, a_obs, seen, dt, draws, signals
            )
            out = self.filter(fin, draws)
            bad += self._lane_predictions(results, at, fin, out, batch, ids, valid)
            keysets[at] = self.sets.keyset.data[var]
            tracks.hyp[sl], tracks.pv[sl], tracks.pa[sl] = out.hyp, out.pv, out.pa
        if L < len(ids):
            cv = (n_hyp == 0).nonzero()[0]
            turn = wrap_angle(yaw[cv] - tracks.yaw[slots[cv]]) / safe_dt[cv]
            yaw_rate = _clip(np.where(seen[cv], turn, 0.0), -p.max_yaw_rate, p.max_yaw_rate)
            bad += self._cv_predictions(results, cv, vid, x, y, yaw, v, yaw_rate, ids, valid)
        # Tracks not in this list keep their state until track_timeout: a re-appearing
        # track continues its filter.
        tracks.stamp[slots], tracks.v[slots], tracks.yaw[slots] = now, v, raw_yaw
        tracks.keyset[slots] = keysets
        if not bad:
            return CycleResult(results, rejected)
        return _without(results, set(bad), valid, rejected)

    def _lane_predictions(
        self,
        results: list[AgentPrediction | None],
        at: NDArray[np.int64],
        fin: FilterInput,
        out: FilterOutput,
        batch: PathBatch,
        ids: list[int],
        valid: list[int],
    ) -> list[int]:
        """Trajectories of the lane agents ``at`` into ``results``; the agents that overflowed."""
        # A mode no particle holds moves at the agent's observed speed.
        probs = out.probs.take(batch.cell)
        v_obs = fin.v_obs.take(batch.cell // out.probs.shape[1])
        v_mode = np.where(probs > 0.0, out.v_mode.take(batch.cell), v_obs)
        traj = self.trajectories(batch, v_mode)
        bad = []
        # The paths' points are finite, and so is every product in trajectories for a speed
        # under 1e100 m/s from a finite s0: only otherwise can a point overflow.
        plain = (np.abs(v_mode) < 1e100).all() and np.isfinite(batch.s0).all()
        if not plain and not np.isfinite(traj.sum()):  # one sum is cheaper than a mask of all
            ok = np.isfinite(traj).all(axis=(1, 2))
            bad = at[np.unique(np.repeat(np.arange(len(at)), fin.n_hyp)[~ok])].tolist()
        agents = self._lane_results(at, batch.variants, batch.pos, fin.n_hyp, probs, traj, ids, valid)
        if len(at) == len(results):
            results[:] = agents
        else:
            for k, agent in zip(at.tolist(), agents, strict=True):
                results[k] = agent
        return bad

    def _cv_predictions(
        self,
        results: list[AgentPrediction | None],
        cv: NDArray[np.int64],
        vid: NDArray[np.int64],
        x: Array,
        y: Array,
        yaw: Array,
        v: Array,
        yaw_rate: Array,
        ids: list[int],
        valid: list[int],
    ) -> list[int]:
        """Constant-turn-rate modes of the agents ``cv`` (off every lane) into ``results``;
        the agents that overflowed."""
        traj = constant_turn_rate(x[cv], y[cv], yaw[cv], v[cv], yaw_rate, self.t)
        rows = cv.tolist()
        for j, k in enumerate(rows):
            mode = ModePrediction("constant_velocity", 1.0, (), traj[j])
            results[k] = AgentPrediction(ids[k], valid[k], self.sets.agent_lanes[vid[k]], (mode,))
        finite = np.isfinite(traj).all(axis=(1, 2)).tolist()
        return [k for k, ok in zip(rows, finite, strict=True) if not ok]

    def _lane_results(
        self,
        at: NDArray[np.int64],
        vids: list[int],
        pos: NDArray[np.int64],
        n_hyp: NDArray[np.int64],
        probs: Array,
        traj: Array,
        ids: list[int],
        valid: list[int],
    ) -> list[AgentPrediction]:
        """The lane-following agents' predictions, modes in their variant's order; ``pos``:
        each mode's place in the variants' columns."""
        sets = self.sets
        kinds, lanes = sets.kind.data.take(pos).tolist(), sets.lane_ids.data.take(pos).tolist()
        modes = tuple(_tuples(ModePrediction, zip(kinds, probs.tolist(), lanes, list(traj), strict=True)))
        ends = n_hyp.cumsum()
        per_agent = map(modes.__getitem__, map(slice, (ends - n_hyp).tolist(), ends.tolist()))
        if len(at) == len(ids):  # every agent on a lane, the usual case: no reordering
            agent_ids, indices = ids, valid
        else:
            rows = at.tolist()
            agent_ids, indices = map(ids.__getitem__, rows), map(valid.__getitem__, rows)
        agents = zip(agent_ids, indices, map(sets.agent_lanes.__getitem__, vids), per_agent, strict=True)
        return list(_tuples(AgentPrediction, agents))

    def _hypotheses(
        self, x: Array, y: Array, yaw: Array, v: Array, slots: NDArray[np.int64]
    ) -> tuple[NDArray[np.int64], Array, NDArray[np.int64]]:
        """Per agent: its variant (see HypothesisSets) and its first association row; plus
        every association's arc length [m]."""
        p = self.params
        n = len(x)
        if self.graph is None or n == 0:
            return np.full(n, self.sets.empty, np.int64), np.zeros(0), np.zeros(n + 1, np.int64)
        assoc = self.associate(x, y, yaw)
        first = assoc.agent.searchsorted(np.arange(n + 1))
        reach = np.maximum(p.min_distance, np.maximum(v, 0.0) * p.horizon)
        bucket = np.ceil(np.maximum(assoc.s + reach[assoc.agent], 1.0) / p.distance_bucket).astype(
            np.int64
        )
        combo = self._combinations(assoc, first, bucket, slots)
        return self.sets.narrowed(combo, assoc.s, first), assoc.s, first

    def _combinations(
        self,
        assoc: Association,
        first: NDArray[np.int64],
        bucket: NDArray[np.int64],
        slots: NDArray[np.int64],
    ) -> NDArray[np.int64]:
        """Combination id of each agent. An agent's candidate lanes and buckets change only
        every few metres, so agents whose signature is the one their track remembers keep its
        combination; only the others are looked up (and remembered)."""
        C = self.params.max_candidate_lanes
        n = len(slots)
        # Row k: agent k's candidate lanes, then their buckets (-1 where it has fewer).
        cell = np.arange(len(assoc.agent)) + (assoc.agent * (2 * C) - first[assoc.agent])
        signature = np.full(n * 2 * C, -1, np.int64)
        signature[cell], signature[cell + C] = assoc.lane, bucket
        signature = signature.reshape(n, 2 * C)
        tracks = self._tracks
        combo = tracks.combo[slots]
        changed = ((combo < 0) | (signature != tracks.signature.take(slots, axis=0)).any(axis=1)).nonzero()[0]
        if len(changed):
            lanes, buckets, bounds = assoc.lane.tolist(), bucket.tolist(), first.tolist()
            combo[changed] = [
                self.sets.combination(
                    tuple(lanes[bounds[k] : bounds[k + 1]]), tuple(buckets[bounds[k] : bounds[k + 1]])
                )
                for k in changed.tolist()
            ]
            at = slots[changed]
            tracks.signature[at], tracks.combo[at] = signature[changed], combo[changed]
        return combo

    def _particles(
        self,
        slots: NDArray[np.int64],
        keyset: NDArray[np.int64],
        n_hyp: NDArray[np.int64],
        v_obs: Array,
        seen: NDArray[np.bool_],
        draws: Draws,
    ) -> tuple[NDArray[np.int64], Array, Array]:
        """The lane agents' particles (hypothesis, speed, acceleration) as their tracks left
        them, moved to this cycle's hypotheses; new filters spread uniformly over them."""
        tracks = self._tracks
        old = tracks.keyset[slots]
        hyp, pv, pa = tracks.hyp.take(slots, axis=0), tracks.pv.take(slots, axis=0), tracks.pa.take(slots, axis=0)
        fresh = (old < 0) | ~seen
        moved = (~fresh & (old != keyset)).nonzero()[0]
        if len(moved):
            remaps = self._remaps
            remaps.bound()
            where = list(map(remaps.locate, old[moved].tolist(), keyset[moved].tolist()))
            u = self.rng.random((len(moved), hyp.shape[1]))
            hyp[moved] = remaps.move(where, n_hyp[moved], hyp[moved], u)
        if fresh.any():
            uniform = np.minimum((draws.hyp * n_hyp[:, None]).astype(np.int64), n_hyp[:, None] - 1)
            hyp = np.where(fresh[:, None], uniform, hyp)
            pv = np.where(fresh[:, None], v_obs[:, None], pv)
            pa = np.where(fresh[:, None], 0.0, pa)
        return hyp, pv, pa

    def _filter_input(
        self,
        at: NDArray[np.int64],
        vid: NDArray[np.int64],
        slots: NDArray[np.int64],
        assoc_s: Array,
        first: NDArray[np.int64],
        x: Array,
        y: Array,
        yaw: Array,
        v: Array,
        a_obs: Array,
        seen: NDArray[np.bool_],
        dt: Array,
        draws: Draws,
        signals: list[int],
    ) -> tuple[FilterInput, PathBatch]:
        """``at``: the lane agents; ``vid``, ``slots``: their variants and track slots;
        ``signals``: their indicators' sides (SIDE, 0: no evidence)."""
        p = self.params
        sets = self.sets
        L = len(at)
        n_hyp = sets.count.data[vid]
        H = int(n_hyp.max())
        # Each mode's cell in the (L, H) tables and its place in the variants' columns.
        start = n_hyp.cumsum() - n_hyp
        mode = np.arange(int(n_hyp.sum()))
        cell = mode + (np.arange(0, L * H, H) - start).repeat(n_hyp)
        pos = mode + (sets.start.data[vid] - start).repeat(n_hyp)
        agents = at.repeat(n_hyp)
        v_rows = v[at]
        hyp, pv, pa = self._particles(slots, sets.keyset.data[vid], n_hyp, v_rows, seen[at], draws)
        batch = self._paths.batch(
            sets, vid.tolist(), sets.rows.data[pos], assoc_s[sets.cand.data[pos] + first[agents]]
        )
        batch.s0, dist, dyaw, batch.row = self.fit_pose(batch, x[agents], y[agents], yaw[agents])
        batch.cell, batch.pos = cell, pos
        lik = np.zeros(L * H)
        lik[cell] = np.exp(-0.5 * (dist / p.sigma_pose) ** 2 - 0.5 * (dyaw / p.sigma_heading) ** 2)
        if self._signals is not None and any(signals):
            lik[cell] *= self._signals.factors(list(map(sets.hyps.__getitem__, batch.variants)), batch.s0, signals)
        # Drivers keep their speed unless a curve, a lower limit or a line ahead makes them slow.
        v_exp = np.zeros(L * H)
        v_exp[cell] = np.minimum(self.expected_speeds(batch), np.maximum(v[agents], 0.0))
        return FilterInput(
            n_hyp,
            lik.reshape(L, H),
            v_exp.reshape(L, H),
            np.maximum(v_rows, 0.0),
            a_obs[at],
            seen[at],
            dt[at],
            hyp,
            pv,
            pa,
        ), batch

    # -- the steps the reference re-implements as loops ------------------------------
    def associate(self, x: Array, y: Array, yaw: Array) -> Association:
        p = self.params
        return self.graph.associate(
            x,
            y,
            yaw,
            max_distance=p.assoc_distance,
            max_heading=p.assoc_heading,
            max_candidates=p.max_candidate_lanes,
        )

    def expected_speeds(self, batch: PathBatch) -> Array:
        return expected_speeds(batch)

    def fit_pose(
        self, batch: PathBatch, x: Array, y: Array, yaw: Array
    ) -> tuple[Array, Array, Array, NDArray[np.int64]]:
        return fit_pose(batch, x, y, yaw, POSE_WINDOW)

    def filter(self, f: FilterInput, d: Draws) -> FilterOutput:
        """Rejuvenate, predict, weight, resample: all tracks at once (in place where a
        temporary would cost an allocation per step)."""
        p = self.params
        L, P = f.hyp.shape
        H = f.lik.shape[1]
        # Only the few re-drawn particles (rejuvenation, 10 %) are computed.
        redrawn = (d.rejuvenate < p.rejuvenation).ravel().nonzero()[0]
        n = f.n_hyp[redrawn // P]
        hyp = f.hyp.copy()
        hyp.ravel()[redrawn] = np.minimum((d.hyp.ravel()[redrawn] * n).astype(np.int64), n - 1)
        # Flat indices into the (L, H) tables: cheaper than take_along_axis on small arrays.
        flat = (hyp + np.arange(0, L * H, H)[:, None]).ravel()
        # Each particle's hypothesis' expected speed and pose consistency, in one gather.
        pair = np.empty((L * H, 2))
        pair[:, 0], pair[:, 1] = f.v_exp.ravel(), f.lik.ravel()
        v_exp, lik = pair.take(flat, axis=0).T
        a, v = self._move(f, d, v_exp.reshape(L, P))
        w = self._likelihoods(f, a, v, lik.reshape(L, P))
        # Normalising is left to the few per-row results: the cumulative sums resampling needs
        # end in each row's total, weighted mean speeds need no normalising at all.
        cum = w.cumsum(axis=1)
        total = cum[:, -1].copy()
        lost = ~(total > 0.0)
        if lost.any():  # no particle fits the observation: all of them equally likely
            w[lost], total[lost] = 1.0, P
            cum[lost] = np.arange(1.0, P + 1.0)
        probs = np.bincount(flat, w.ravel(), L * H).reshape(L, H)
        vsum = np.bincount(flat, (w * v).ravel(), L * H).reshape(L, H)
        v_mode = np.divide(vsum, probs, out=np.zeros((L, H)), where=probs > 0.0)
        probs /= total[:, None]
        idx = systematic_resample(cum, total, d.resample)
        return FilterOutput(
            probs,
            v_mode,
            hyp.take(idx).reshape(L, P),
            v.take(idx).reshape(L, P),
            a.take(idx).reshape(L, P),
        )

    def _move(self, f: FilterInput, d: Draws, v_exp: Array) -> tuple[Array, Array]:
        """Each particle's acceleration (relaxing towards its hypothesis' speed, plus noise)
        and its speed one ``dt`` later."""
        p = self.params
        a = v_exp - f.pv
        a /= p.relax_time
        _clip(a, -p.max_decel, p.max_accel, out=a)
        a += p.accel_noise * d.accel
        v = a * f.dt[:, None]
        v += f.pv
        v += p.speed_noise * d.speed
        np.maximum(v, 0.0, out=v)
        return a, v

    def _likelihoods(self, f: FilterInput, a: Array, v: Array, lik: Array) -> Array:
        """Unnormalised weights: pose x heading consistency times the speed and acceleration
        ones, the product as one exp of the summed exponents."""
        p = self.params
        expo = _scaled_square(v - f.v_obs[:, None], p.sigma_speed)
        accel = _scaled_square(a - f.a_obs[:, None], p.sigma_accel)
        if not f.has_a.all():
            accel[~f.has_a] = 0.0
        expo += accel
        expo *= -0.5
        w = np.exp(expo, out=expo)
        w *= lik
        return w

    def trajectories(self, batch: PathBatch, v: Array) -> Array:
        """(modes, points, 5) timed trajectories along each mode's path, all modes at once."""
        p = self.params
        t = self.t
        v0 = np.maximum(v, 0.0)
        out = np.empty((len(v0), len(t), 5))
        out[..., 0] = t
        vel = out[..., 4]
        # Drivers keep their speed where the path lets them and slow down comfortably for
        # its curves and lower limits (the profile the weighting expects); stop modes brake
        # to their line instead.
        dist = batch.stop_s - batch.s0
        going = ~np.isfinite(dist)
        s = profiled_motion(batch, v0, t, p.time_step, going, vel)
        far = s[:, -1].copy()  # s never decreases along a mode
        stops = (~going).nonzero()[0]
        if len(stops):
            decel = stopping_decel(v0[stops], dist[stops], p.max_decel)
            brake, db = stops[decel > 0.0], decel[decel > 0.0]
            v0b = v0[brake]
            t_stop = v0b / db
            tt = np.minimum(t[None, :], t_stop[:, None])
            s[brake] = batch.s0[brake, None] + v0b[:, None] * tt - 0.5 * db[:, None] * tt**2
            vel[brake] = np.where(
                t[None, :] >= t_stop[:, None],
                0.0,
                np.maximum(v0b[:, None] - db[:, None] * t[None, :], 0.0),
            )
            far[brake] = s[brake].max(axis=1)
        # Only the few modes that reach their path's end within the horizon are clamped there.
        dead_end = (far >= batch.length).nonzero()[0]
        if len(dead_end):
            s_end, end = s[dead_end], batch.length[dead_end, None]
            vel[dead_end] = np.where(s_end >= end, 0.0, vel[dead_end])  # the mode waits there
            s[dead_end] = np.minimum(s_end, end)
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
        return out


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
    decel = paths.comfort_decel
    # a driver no faster than every target speed ahead never brakes
    row = batch.row
    ahead = row + (paths.columns[0].take(row) < batch.s0)
    profiled = going & (v0 > 1e-3) & (v0 > paths.slowest_ahead.take(ahead))
    idx, kept = profiled.nonzero()[0], (~profiled).nonzero()[0]
    M, T = len(idx), len(t)
    s = np.empty((len(v0), T))
    s[kept] = batch.s0.take(kept)[:, None] + v0.take(kept)[:, None] * t
    vel[kept] = v0.take(kept)[:, None]
    if not M:
        return s
    # The profile segments from the one holding the mode's s0 up to the one it reaches at
    # its own speed within the horizon (braking only shortens that), and after them one that
    # stands for the path's end.
    row = row.take(idx)
    first, last = paths.profile_segment.take(row), paths.profile_last.take(row)
    s0, u0 = batch.s0.take(idx), v0.take(idx)
    reach = batch.base.take(idx) + s0 + u0 * float(t[-1])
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
    u = u0.repeat(n)
    # The constant-speed part ends where the bound falls to u, so braking starts at u, or at
    # once (at the bound's speed) in a segment entered above it; none where u stays under.
    c_end = np.minimum(np.maximum((bound - u * u) / (2.0 * decel), sa), sb)
    t_const = (c_end - sa) / u
    v_brake = np.minimum(np.maximum(u, v_end), v_start)
    t_seg = (v_brake - v_end) / decel
    t_seg += t_const
    t_end = np.cumsum(t_seg)
    t_end -= np.repeat(t_end[seg_start] - t_seg[seg_start], n)
    t_start = t_end - t_seg
    t_brake = t_start + t_const
    # Each segment in two pieces, on each of which s = a + (w - c t) t and the speed is
    # w - 2 c t: at u until t_brake (c = 0, s = sa + u (t - t_start)), then braking from
    # v_brake (c = decel / 2, s following from the bound). The path's end: s = length,
    # standing (its constant-speed piece).
    length = batch.length.take(idx)
    piece = np.empty((total, 2, 2))  # a, w
    const, brake = piece[:, 0], piece[:, 1]
    np.subtract(sa, u * t_start, out=const[:, 0])
    const[:, 1] = u
    v_lin = v_brake + decel * t_brake
    np.subtract(bound, v_lin * v_lin, out=brake[:, 0])
    brake[:, 0] /= 2.0 * decel
    brake[:, 1] = v_lin
    piece[end, 0, 0], piece[end, 0, 1] = length, 0.0
    # Each query's piece: the queries before a piece's end and after the previous one's, the
    # path's end taking the rest. The constant-speed piece runs on 1e-9 s past t_brake so that
    # a query at a segment's start (t = 0 above all) keeps u whatever the times' rounding.
    piece_end = np.empty((total, 2))
    np.minimum(t_brake + 1e-9, t_end, out=piece_end[:, 0])
    piece_end[:, 1] = t_end
    piece_end /= step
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
    s[idx] = np.minimum(s_q, length[:, None], out=s_q)
    vel[idx] = w - ct
    return s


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


# [m] behind and ahead of the associated position where the agent is looked for on a path:
# keeps a ring path that comes back near its start from matching the wrong lap.
POSE_WINDOW = (5.0, 25.0)


def fit_pose(
    batch: PathBatch, x: Array, y: Array, yaw: Array, window: tuple[float, float]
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
    k_lo = _clip(k_lo, batch.first, last_seg)
    k_hi = _clip(k_hi, k_lo, last_seg)
    n = k_hi - k_lo + 1
    start = n.cumsum() - n
    mode = np.arange(M).repeat(n)
    seg = np.arange(int(n.sum())) + (k_lo - start).repeat(n)
    ax, ay, dx, dy, len2 = paths.segments.take(seg, axis=0).T
    px, py = x.take(mode) - ax, y.take(mode) - ay
    t = px * dx
    t += py * dy
    t /= len2
    _clip(t, 0.0, 1.0, out=t)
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


def systematic_resample(cumulative: Array, total: Array, offsets: Array) -> NDArray[np.int64]:
    """Row-wise systematic resampling of ``(L, P)`` weights given by their cumulative sums along
    each row, whose totals are ``total`` (> 0), with offsets ``(L,)`` in [0, 1): the chosen
    particles as indices into the weights' ravel(), row after row. ``cumulative`` is used up.

    Index i of row r is the first j with ``(offsets[r] + i) / P < cumulative[r, j] / total[r]``,
    as in filterpy's loop; computed by counting how many positions fall below each cumulative
    weight (the same up to a rounding tie at the last bit).
    """
    L, P = cumulative.shape
    below = cumulative
    below *= (P / total)[:, None]
    below -= offsets[:, None]
    np.ceil(below, out=below)  # >= 0 already: the offsets are under 1
    np.minimum(below, P, out=below)
    below[:, -1] = P  # every position is below the total, even if it rounds under it
    below = below.astype(np.int64).ravel()  # positions below each cumulative weight ...
    counts = np.empty_like(below)  # ... and per weight: differences along the flat rows,
    counts[0] = below[0]
    np.subtract(below[1:], below[:-1], out=counts[1:])
    counts[::P] = below[::P]  # except at each row's first weight
    return np.arange(L * P).repeat(counts)


def constant_turn_rate(x: Array, y: Array, yaw: Array, v: Array, omega: Array, t: Array) -> Array:
    """(agents, points, 5) constant speed, constant yaw-rate trajectories."""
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


def build_graph(
    lanes: MapLanes, stop_lines: StopLines | None, params: PredictionParams
) -> LaneGraph:
    """The lane graph with the grid and classification settings of ``params``."""
    return LaneGraph(
        lanes,
        stop_lines,
        cell=params.grid_cell,
        max_lat_accel=params.max_lat_accel,
        forward_heading=params.forward_heading,
        branch_heading_distance=params.branch_heading_distance,
    )
