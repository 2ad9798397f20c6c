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
"""

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from itertools import chain
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from giveway.geometry import wrap_angle
from giveway.schemas.v1 import MapLanes, StopLines, TrackedObject
from giveway.services.prediction.lanes import Association, Hypothesis, LaneGraph
from giveway.services.prediction.params import PredictionParams

Array = NDArray[np.float64]


def _clip(a, lo, hi):
    """np.clip without its Python-level dispatch (several microseconds a call on small arrays)."""
    return np.minimum(np.maximum(a, lo), hi)


def _wrap_path_angle(angle: Array) -> Array:
    """wrap_angle for angles of moderate size (path yaws, differences of wrapped angles):
    floor instead of the float remainder, several times faster on the cycle's arrays."""
    return angle - 2.0 * np.pi * np.floor((angle + np.pi) / (2.0 * np.pi))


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


@dataclass(slots=True)
class _Track:
    stamp: float
    v: float
    yaw: float
    keys: tuple[HypKey, ...] = ()
    hyp: NDArray[np.int64] | None = None
    pv: Array | None = None
    pa: Array | None = None


class _AgentHyps(NamedTuple):
    lane_ids: tuple[str, ...]
    hyps: list[Hypothesis]
    keys: tuple[HypKey, ...]
    rows: NDArray[np.int64]  # each hypothesis' index in the predictor's path tables
    cand: NDArray[np.int64]  # association row giving each hypothesis' start, from ``first``
    first: int  # this agent's first association row


_NONE = np.zeros(0, np.int64)
_NO_HYPS = _AgentHyps((), [], (), _NONE, _NONE, 0)


@dataclass
class Draws:
    """Every random number one cycle uses, drawn in one fixed order (shared with the reference)."""

    remap: Array  # (L, P) uniform: which compatible hypothesis a particle moves to
    rejuvenate: Array  # (L, P) uniform: is the particle re-drawn
    hyp: Array  # (L, P) uniform: hypothesis of a re-drawn or new particle
    speed: Array  # (L, P) standard normal
    accel: Array  # (L, P) standard normal
    resample: Array  # (L,) uniform offsets of systematic resampling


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


@dataclass(frozen=True)
class PathBatch:
    """Every lane mode of one cycle, row-major by agent. ``table`` holds the paths of every
    hypothesis the predictor has met, side by side; each mode points at its own rows."""

    hyps: list[Hypothesis]
    table: Array  # (N, 5) rows of Hypothesis.table, path after path
    first: NDArray[np.int64]  # (M,) first row of each mode
    count: NDArray[np.int64]  # (M,) rows of each mode
    length: Array  # (M,) [m] path length
    stop_s: Array  # (M,) [m] where a stop mode halts (inf otherwise)
    s0: Array  # (M,) [m] agent's position along the path
    base: Array  # (M,) [m] offsets that lay the paths side by side on one axis, 1 m apart
    gs: Array  # (N,) [m] the table's arc lengths on that common axis
    columns: Array  # (5, N) the table's columns, each contiguous (cheap gathers and interp)


class PathTables:
    """Every hypothesis met so far laid side by side in one table, so that a cycle's modes are
    index arrays into it instead of a fresh concatenation of their paths."""

    def __init__(self) -> None:
        self.row: dict[HypKey, int] = {}
        self.table = np.zeros((0, 5))
        self.columns = np.zeros((5, 0))
        self.gs = np.zeros(0)
        self.first = np.zeros(0, np.int64)
        self.count = np.zeros(0, np.int64)
        self.length = np.zeros(0)
        self.stop_s = np.zeros(0)
        self.base = np.zeros(0)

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
        self.columns = np.ascontiguousarray(self.table.T)
        self.gs = np.concatenate((self.gs, table[:, 0] + np.repeat(base, count)))
        self.count = np.concatenate((self.count, count))
        self.length = np.concatenate((self.length, length))
        self.stop_s = np.concatenate((self.stop_s, [h.stop_s for h in hyps]))
        self.base = np.concatenate((self.base, base))

    def batch(self, hyps: list[Hypothesis], rows: NDArray[np.int64], s0: Array) -> PathBatch:
        return PathBatch(
            hyps,
            self.table,
            self.first[rows],
            self.count[rows],
            self.length[rows],
            self.stop_s[rows],
            s0,
            self.base[rows],
            self.gs,
            self.columns,
        )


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


def remap_particles(
    table: NDArray[np.int64], count: NDArray[np.int64], n_new: int, hyp: NDArray[np.int64], u: Array
) -> NDArray[np.int64]:
    """Move particles to a new hypothesis compatible with their old one (uniformly among several,
    e.g. when a split enters the horizon); particles with none go anywhere."""
    c = count[hyp]
    pick = np.minimum((u * np.maximum(c, 1)).astype(np.int64), np.maximum(c - 1, 0))
    anywhere = np.minimum((u * n_new).astype(np.int64), n_new - 1)
    return np.where(c > 0, table[hyp, pick], anywhere)


_REMAP_CACHE_LIMIT = 20_000


class Predictor:
    """Stateful across cycles (tracks and their particles); pure given its inputs and seed."""

    def __init__(self, params: PredictionParams, graph: LaneGraph | None = None) -> None:
        self.params = params
        self.graph = graph
        self.rng = np.random.default_rng(params.seed)
        self.tracks: dict[int, _Track] = {}
        self._combos: dict[tuple[tuple[int, int], ...], tuple] = {}
        self._remaps: dict[tuple, tuple[NDArray[np.int64], NDArray[np.int64]]] = {}
        self._paths = PathTables()
        self.t = np.arange(params.points) * params.time_step

    def set_map(self, graph: LaneGraph | None) -> None:
        """New lanes invalidate every hypothesis; tracks restart their filters."""
        self.graph = graph
        self.tracks.clear()
        self._combos.clear()
        self._remaps.clear()
        self._paths = PathTables()

    # -- the cycle -----------------------------------------------------------------
    def step(self, objects: Sequence[TrackedObject], now: float) -> CycleResult:
        p = self.params
        rejected: list[tuple[int, str]] = []
        ids = [o.track_id for o in objects]
        cols = np.fromiter(
            chain.from_iterable([(o.x, o.y, o.yaw, o.v) for o in objects]), float, 4 * len(ids)
        ).reshape(len(ids), 4)
        if np.isfinite(cols).all() and len(set(ids)) == len(ids):
            valid = list(range(len(ids)))  # the usual list: nothing to reject, no copies
        else:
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
            cols = cols[valid]
            ids = [ids[i] for i in valid]
        self.tracks = {k: tr for k, tr in self.tracks.items() if now - tr.stamp <= p.track_timeout}
        n = len(ids)
        x, y, raw_yaw, v = np.ascontiguousarray(cols.T)
        yaw = wrap_angle(raw_yaw)  # any finite yaw is legal on the wire; differences must stay finite
        get = self.tracks.get
        prev = [get(tid) for tid in ids]
        # A new track reads as one last seen now at rest: dt = 0 marks it unseen.
        last = np.fromiter(
            chain.from_iterable(
                [(now, 0.0, 0.0) if tr is None else (tr.stamp, tr.v, tr.yaw) for tr in prev]
            ),
            float,
            3 * n,
        ).reshape(n, 3)
        dt = now - last[:, 0]
        seen_before = dt > 1e-6
        safe_dt = np.where(seen_before, dt, 1.0)
        a_obs = np.where(seen_before, (v - last[:, 1]) / safe_dt, 0.0)
        yaw_rate = np.where(seen_before, wrap_angle(yaw - last[:, 2]) / safe_dt, 0.0)

        per_agent, assoc_s = self._hypotheses(x, y, yaw, v)
        lane_rows = [k for k in range(n) if per_agent[k].hyps]
        L, P = len(lane_rows), p.particles
        draws = Draws(
            self.rng.random((L, P)),
            self.rng.random((L, P)),
            self.rng.random((L, P)),
            self.rng.standard_normal((L, P)),
            self.rng.standard_normal((L, P)),
            self.rng.random(L),
        )

        finite = [True] * n
        results: list[AgentPrediction | None] = [None] * n
        states: list[tuple] = [((), None, None, None)] * n
        if L:
            fin, batch = self._filter_input(
                lane_rows, per_agent, assoc_s, prev, x, y, yaw, v, a_obs, seen_before, dt, draws
            )
            out = self.filter(fin, draws)
            valid_mode = np.arange(out.probs.shape[1])[None, :] < fin.n_hyp[:, None]
            # A mode no particle holds moves at the agent's observed speed.
            v_mode = np.where(out.probs > 0.0, out.v_mode, fin.v_obs[:, None])[valid_mode]
            traj = self.trajectories(batch, v_mode)
            if not np.isfinite(traj).all():
                ok = np.isfinite(traj).all(axis=(1, 2))
                for r in np.unique(np.repeat(np.arange(L), fin.n_hyp)[~ok]).tolist():
                    finite[lane_rows[r]] = False
            trajs = list(traj)
            new = tuple.__new__  # a NamedTuple built without its Python-level __new__
            m = 0
            for k, row, hyp, pv, pa in zip(
                lane_rows,
                out.probs.tolist(),
                list(out.hyp),
                list(out.pv),
                list(out.pa),
                strict=True,
            ):
                ah = per_agent[k]
                states[k] = (ah.keys, hyp, pv, pa)
                modes = tuple(
                    [
                        new(ModePrediction, (hy.kind, pr, hy.lane_ids, tj))
                        for hy, pr, tj in zip(ah.hyps, row, trajs[m : m + len(ah.hyps)], strict=False)
                    ]
                )
                m += len(ah.hyps)
                results[k] = new(AgentPrediction, (ids[k], valid[k], ah.lane_ids, modes))
        cv_rows = [k for k in range(n) if results[k] is None]
        if cv_rows:
            cv = constant_turn_rate(
                x[cv_rows],
                y[cv_rows],
                yaw[cv_rows],
                v[cv_rows],
                _clip(yaw_rate[cv_rows], -p.max_yaw_rate, p.max_yaw_rate),
                self.t,
            )
            for j, ok in zip(cv_rows, np.isfinite(cv).all(axis=(1, 2)).tolist(), strict=True):
                finite[j] = ok
            for j, k in enumerate(cv_rows):
                lane_ids = per_agent[k].lane_ids
                mode = ModePrediction("constant_velocity", 1.0, (), cv[j])
                results[k] = AgentPrediction(ids[k], valid[k], lane_ids, (mode,))
        # Tracks not in this list keep their state until track_timeout: a re-appearing
        # track continues its filter. A known track's record is updated in place (its old
        # particles were read above).
        tracks = self.tracks
        for tid, tr, (_, _, yw, vv), (keys, hyp, pv, pa) in zip(
            ids, prev, cols.tolist(), states, strict=True
        ):
            if tr is None:
                tracks[tid] = _Track(now, vv, yw, keys, hyp, pv, pa)
            else:
                tr.stamp, tr.v, tr.yaw, tr.keys, tr.hyp, tr.pv, tr.pa = (
                    now, vv, yw, keys, hyp, pv, pa
                )
        if all(finite):
            return CycleResult(results, rejected)
        agents = []
        for k in range(n):
            agent = results[k]
            if finite[k]:
                agents.append(agent)
            else:  # extreme but finite inputs (coordinates near 1e308) can overflow
                reason = f"track {agent.track_id}: prediction overflows (extreme values)"
                rejected.append((valid[k], reason))
        return CycleResult(agents, rejected)

    def _hypotheses(self, x: Array, y: Array, yaw: Array, v: Array) -> tuple[list[_AgentHyps], Array]:
        """Per agent: associated lanes, hypotheses (deduplicated, at most max_modes) and which
        association row puts the agent along each; plus every association's arc length [m]."""
        p = self.params
        n = len(x)
        if self.graph is None or n == 0:
            return [_NO_HYPS] * n, np.zeros(0)
        assoc = self.associate(x, y, yaw)
        bounds = np.searchsorted(assoc.agent, np.arange(n + 1)).tolist()
        reach = np.maximum(p.min_distance, np.maximum(v, 0.0) * p.horizon)
        bucket = np.ceil(np.maximum(assoc.s + reach[assoc.agent], 1.0) / p.distance_bucket).astype(
            np.int64
        )
        lanes, buckets = assoc.lane.tolist(), bucket.tolist()
        combos = self._combos
        new = tuple.__new__  # a NamedTuple built without its Python-level __new__
        out = []
        for k in range(n):
            lo, hi = bounds[k], bounds[k + 1]
            key = (tuple(lanes[lo:hi]), tuple(buckets[lo:hi]))
            combo = combos.get(key)
            if combo is None:
                combo = combos[key] = self._combine(key)
            hyps, keys, cand, rows, stop_s, ids = combo
            if stop_s is not None:  # drop stop modes whose line the agent has passed
                keep = ~(stop_s < assoc.s[cand + lo] - 1.0)
                if not keep.all():
                    hyps = [h for h, kp in zip(hyps, keep.tolist(), strict=True) if kp]
                    keys = tuple(h.key for h in hyps)
                    rows, cand = rows[keep], cand[keep]
            out.append(new(_AgentHyps, (ids, hyps, keys, rows, cand, lo)))
        return out, assoc.s

    def _combine(
        self, key: tuple[tuple[int, ...], tuple[int, ...]]
    ) -> tuple[
        list[Hypothesis],
        tuple[HypKey, ...],
        NDArray[np.int64],
        NDArray[np.int64],
        Array | None,
        tuple[str, ...],
    ]:
        """Hypotheses of an agent whose candidate lanes (best first) and reach buckets are ``key``:
        each future once, from the best candidate lane that yields it."""
        p = self.params
        found: dict[HypKey, tuple[Hypothesis, int]] = {}
        for c, (lane, nb) in enumerate(zip(*key, strict=True)):
            for h in self.graph.hypotheses(
                lane, nb * p.distance_bucket, bucket=p.distance_bucket, max_modes=p.max_modes
            ):
                # The same future seen from an overlapping lane (junction entry) is one mode.
                if not any(_compatible(f, h.key) for f in found):
                    found[h.key] = (h, c)
        items = list(found.values())[: p.max_modes]
        hyps = [h for h, _ in items]
        stop_s = (
            np.array([h.stop_s for h in hyps]) if any(h.kind == "stop" for h in hyps) else None
        )
        ids = self.graph.lane_ids(list(key[0]))
        cand = np.array([c for _, c in items], np.int64)
        return hyps, tuple(h.key for h in hyps), cand, self._paths.rows(hyps), stop_s, ids

    def _filter_input(
        self,
        rows: list[int],
        per_agent: list[_AgentHyps],
        assoc_s: Array,
        prev: list[_Track | None],
        x: Array,
        y: Array,
        yaw: Array,
        v: Array,
        a_obs: Array,
        seen: NDArray[np.bool_],
        dt: Array,
        draws: Draws,
    ) -> tuple[FilterInput, PathBatch]:
        p = self.params
        L, P = len(rows), p.particles
        at = np.fromiter(rows, np.int64, L)  # indexing with an array, not a list, is cheap
        mine = [per_agent[k] for k in rows]
        n_hyp = np.fromiter([len(ah.hyps) for ah in mine], np.int64, L)
        H = int(n_hyp.max())
        lik = np.zeros((L, H))
        zeros_i, zeros_f = np.zeros(P, np.int64), np.zeros(P)
        hyp_rows, pv_rows, pa_rows = [], [], []
        fresh = np.zeros(L, bool)
        for r, (k, ah) in enumerate(zip(rows, mine, strict=True)):
            tr = prev[k]
            keys = ah.keys
            if tr is None or tr.hyp is None or not seen[k]:
                fresh[r] = True
                hyp_rows.append(zeros_i)
                pv_rows.append(zeros_f)
                pa_rows.append(zeros_f)
                continue
            if tr.keys == keys:
                hyp_rows.append(tr.hyp)
            else:
                pair = (tr.keys, keys)
                mapping = self._remaps.get(pair)
                if mapping is None:
                    if len(self._remaps) > _REMAP_CACHE_LIMIT:
                        self._remaps.clear()
                    mapping = self._remaps[pair] = remap_table(*pair)
                hyp_rows.append(remap_particles(*mapping, len(keys), tr.hyp, draws.remap[r]))
            pv_rows.append(tr.pv)
            pa_rows.append(tr.pa)
        # One C-level concatenation each: np.stack pays Python overhead per row.
        hyp = np.concatenate(hyp_rows).reshape(L, P)
        pv = np.concatenate(pv_rows).reshape(L, P)
        pa = np.concatenate(pa_rows).reshape(L, P)
        v_rows = v[at]
        if fresh.any():
            # New tracks: particles spread uniformly over the hypotheses at the observed speed.
            uniform = np.minimum(
                (draws.hyp * n_hyp[:, None]).astype(np.int64), n_hyp[:, None] - 1
            )
            hyp = np.where(fresh[:, None], uniform, hyp)
            pv = np.where(fresh[:, None], v_rows[:, None], pv)
            pa = np.where(fresh[:, None], 0.0, pa)
        hyps = list(chain.from_iterable([ah.hyps for ah in mine]))
        row_of_mode = np.repeat(np.arange(L), n_hyp)
        col = np.arange(len(hyps)) - np.repeat(np.cumsum(n_hyp) - n_hyp, n_hyp)
        agents = at[row_of_mode]
        batch = self._paths.batch(
            hyps,
            np.concatenate([ah.rows for ah in mine]),
            assoc_s[
                np.concatenate([ah.cand for ah in mine])
                + np.repeat(np.fromiter([ah.first for ah in mine], np.int64, L), n_hyp)
            ],
        )
        s0, dist, dyaw = self.fit_pose(batch, x[agents], y[agents], yaw[agents])
        batch = replace(batch, s0=s0)
        lik[row_of_mode, col] = np.exp(
            -0.5 * (dist / p.sigma_pose) ** 2 - 0.5 * (dyaw / p.sigma_heading) ** 2
        )
        # Drivers keep their speed unless a curve, a lower limit or a line ahead makes them slow.
        v_exp = np.minimum(self.expected_speeds(batch), np.maximum(v[agents], 0.0))
        v_exp_table = np.zeros((L, H))
        v_exp_table[row_of_mode, col] = v_exp
        return FilterInput(
            n_hyp,
            lik,
            v_exp_table,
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
        return expected_speeds(batch, self.params.comfort_decel)

    def fit_pose(
        self, batch: PathBatch, x: Array, y: Array, yaw: Array
    ) -> tuple[Array, Array, Array]:
        return fit_pose(batch, x, y, yaw, POSE_WINDOW)

    def filter(self, f: FilterInput, d: Draws) -> FilterOutput:
        """Rejuvenate, predict, weight, resample: all tracks at once."""
        p = self.params
        L, P = f.hyp.shape
        H = f.lik.shape[1]
        redraw = np.minimum((d.hyp * f.n_hyp[:, None]).astype(np.int64), f.n_hyp[:, None] - 1)
        hyp = np.where(d.rejuvenate < p.rejuvenation, redraw, f.hyp)
        # Flat indices into the (L, H) tables: cheaper than take_along_axis on small arrays.
        flat = (np.arange(L)[:, None] * H + hyp).ravel()
        v_exp = f.v_exp.ravel()[flat].reshape(L, P)
        a = (
            _clip((v_exp - f.pv) / p.relax_time, -p.max_decel, p.max_accel)
            + p.accel_noise * d.accel
        )
        v = np.maximum(f.pv + a * f.dt[:, None] + p.speed_noise * d.speed, 0.0)
        # One exp of the summed exponents: the product of the two consistencies.
        expo = ((v - f.v_obs[:, None]) / p.sigma_speed) ** 2 + np.where(
            f.has_a[:, None], ((a - f.a_obs[:, None]) / p.sigma_accel) ** 2, 0.0
        )
        w = f.lik.ravel()[flat].reshape(L, P) * np.exp(-0.5 * expo)
        total = w.sum(axis=1, keepdims=True)
        w = np.where(total > 0.0, w / np.where(total > 0.0, total, 1.0), 1.0 / P)
        probs = np.bincount(flat, w.ravel(), L * H).reshape(L, H)
        vsum = np.bincount(flat, (w * v).ravel(), L * H).reshape(L, H)
        v_mode = np.where(probs > 0.0, vsum / np.where(probs > 0.0, probs, 1.0), 0.0)
        idx = (systematic_resample(w, d.resample) + np.arange(L)[:, None] * P).ravel()
        return FilterOutput(
            probs,
            v_mode,
            hyp.ravel()[idx].reshape(L, P),
            v.ravel()[idx].reshape(L, P),
            a.ravel()[idx].reshape(L, P),
        )

    def trajectories(self, batch: PathBatch, v: Array) -> Array:
        """(modes, points, 5) timed trajectories along each mode's path, all modes at once."""
        p = self.params
        t = self.t
        v0 = np.maximum(v, 0.0)
        decel = stopping_decel(v0, batch.stop_s - batch.s0, p.max_decel)
        # Most modes keep their speed; only the braking ones need the stopping profile.
        s = batch.s0[:, None] + v0[:, None] * t[None, :]
        vel = np.repeat(v0[:, None], len(t), axis=1)
        brake = np.flatnonzero(decel > 0.0)
        if len(brake):
            v0b, db = v0[brake], decel[brake]
            t_stop = v0b / db
            tt = np.minimum(t[None, :], t_stop[:, None])
            s[brake] = batch.s0[brake, None] + v0b[:, None] * tt - 0.5 * db[:, None] * tt**2
            vel[brake] = np.where(
                t[None, :] >= t_stop[:, None],
                0.0,
                np.maximum(v0b[:, None] - db[:, None] * t[None, :], 0.0),
            )
        end = batch.length[:, None]
        vel = np.where(s >= end, 0.0, vel)  # a dead end: the mode waits there
        s = _clip(s, 0.0, end)
        # Paths side by side on one axis so that one interp serves them all; s stays within
        # [0, length], so the query stays on the mode's own path.
        q = (s + batch.base[:, None]).ravel()
        gs, col = batch.gs, batch.columns
        out = np.empty(s.shape + (5,))
        out[..., 0] = t[None, :]
        out[..., 1] = np.interp(q, gs, col[1]).reshape(s.shape)
        out[..., 2] = np.interp(q, gs, col[2]).reshape(s.shape)
        out[..., 3] = _wrap_path_angle(np.interp(q, gs, col[3]).reshape(s.shape))
        out[..., 4] = vel
        return out


def stopping_decel(v0: Array, distance: Array, max_decel: float) -> Array:
    """Deceleration [m/s^2] that halts at ``distance`` [m]: none if inf, at once when there."""
    d = np.asarray(distance, float)
    finite = np.isfinite(d)
    need = np.where(finite & (d > 0.5), v0**2 / (2.0 * np.where(finite & (d > 0.5), d, 1.0)), 0.0)
    at_line = finite & (d <= 0.5)
    return np.where(at_line, max_decel, np.minimum(need, max_decel))


def expected_speeds(batch: PathBatch, comfort_decel: float) -> Array:
    """Speed [m/s] a driver on each mode's path has at its ``s0``: the lowest of every upcoming
    target speed plus what comfortable braking over the distance to it allows."""
    local_first = np.cumsum(batch.count) - batch.count
    rows = np.repeat(batch.first - local_first, batch.count) + np.arange(int(batch.count.sum()))
    s, vt = batch.columns[0][rows], batch.columns[4][rows]
    start = np.repeat(batch.s0, batch.count)
    allowed = np.sqrt(vt**2 + 2.0 * comfort_decel * np.maximum(s - start, 0.0))
    behind = s < start
    behind[local_first + batch.count - 1] = False  # the last point always counts: no empty groups
    return np.minimum.reduceat(np.where(behind, np.inf, allowed), local_first)


# [m] behind and ahead of the associated position where the agent is looked for on a path:
# keeps a ring path that comes back near its start from matching the wrong lap.
POSE_WINDOW = (5.0, 25.0)


def fit_pose(
    batch: PathBatch, x: Array, y: Array, yaw: Array, window: tuple[float, float]
) -> tuple[Array, Array, Array]:
    """Project each mode's agent onto its path near ``batch.s0``: (s [m], distance [m], yaw
    difference [rad]) per mode. Only the segments overlapping the window are looked at."""
    cs, cx, cy = batch.columns[0], batch.columns[1], batch.columns[2]
    M = len(batch.count)
    gs = batch.gs
    last_seg = batch.first + batch.count - 2
    k_lo = np.searchsorted(gs, batch.base + batch.s0 - window[0], side="left") - 1
    k_hi = np.searchsorted(gs, batch.base + batch.s0 + window[1], side="right") - 1
    k_lo = _clip(k_lo, batch.first, last_seg)
    k_hi = _clip(k_hi, k_lo, last_seg)
    n = k_hi - k_lo + 1
    mode = np.repeat(np.arange(M), n)
    seg = np.repeat(k_lo, n) + np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    ax, ay = cx[seg], cy[seg]
    dx, dy = cx[seg + 1] - ax, cy[seg + 1] - ay
    px, py = x[mode] - ax, y[mode] - ay
    t = _clip((px * dx + py * dy) / np.maximum(dx * dx + dy * dy, 1e-12), 0.0, 1.0)
    d = np.hypot(px - t * dx, py - t * dy)
    start = np.cumsum(n) - n
    # First segment of each mode reaching the mode's minimum distance.
    hits = np.flatnonzero(d == np.repeat(np.minimum.reduceat(d, start), n))
    best = hits[np.searchsorted(hits, start)]
    sa = cs[seg[best]]
    s = sa + t[best] * (cs[seg[best] + 1] - sa)
    dyaw = _wrap_path_angle(yaw - np.arctan2(dy[best], dx[best]))
    return s, d[best], dyaw


def systematic_resample(weights: Array, offsets: Array) -> NDArray[np.int64]:
    """Row-wise systematic resampling of ``(L, P)`` normalised weights, offsets ``(L,)`` in [0, 1).

    Index i of row r is the first j with ``(offsets[r] + i) / P < cumsum(weights[r])[j]``, as
    in filterpy's loop; computed by counting how many positions fall below each cumulative
    weight (the same up to a rounding tie at the last bit).
    """
    L, P = weights.shape
    below = _clip(np.ceil(np.cumsum(weights, axis=1) * P - offsets[:, None]), 0, P)
    below[:, -1] = P  # every position is below the total, even if it rounds under 1
    counts = below.astype(np.int64)
    counts[:, 1:] -= counts[:, :-1].copy()
    return np.repeat(np.broadcast_to(np.arange(P), (L, P)).ravel(), counts.ravel()).reshape(L, P)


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
