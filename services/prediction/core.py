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

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from giveway.geometry import wrap_angle
from giveway.schemas.v1 import MapLanes, StopLines, TrackedObject
from giveway.services.prediction.lanes import Association, Hypothesis, LaneGraph
from giveway.services.prediction.params import PredictionParams

Array = NDArray[np.float64]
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
class _Track:
    stamp: float
    v: float
    yaw: float
    keys: tuple[HypKey, ...] = ()
    hyp: NDArray[np.int64] | None = None
    pv: Array | None = None
    pa: Array | None = None


@dataclass(frozen=True)
class _AgentHyps:
    lane_ids: tuple[str, ...]
    hyps: list[Hypothesis]
    keys: tuple[HypKey, ...]
    starts: list[float]  # [m] where association puts the agent along each hypothesis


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
    """Every lane mode of one cycle, row-major by agent: the paths concatenated into one table."""

    hyps: list[Hypothesis]
    table: Array  # (N, 5) rows of Hypothesis.table, mode after mode
    first: NDArray[np.int64]  # (M,) first row of each mode
    count: NDArray[np.int64]  # (M,) rows of each mode
    length: Array  # (M,) [m] path length
    stop_s: Array  # (M,) [m] where a stop mode halts (inf otherwise)
    s0: Array  # (M,) [m] agent's position along the path
    base: Array  # (M,) [m] offsets that lay the paths side by side on one axis, 1 m apart
    gs: Array  # (N,) [m] the table's arc lengths on that common axis

    @classmethod
    def of(cls, hyps: list[Hypothesis], s0: Array) -> "PathBatch":
        tables = [h.table for h in hyps]
        count = np.fromiter(map(len, tables), np.int64, len(tables))
        table = np.concatenate(tables)
        first = np.cumsum(count) - count
        length = table[first + count - 1, 0].copy()
        base = np.cumsum(length + 1.0) - (length + 1.0)
        return cls(
            hyps,
            table,
            first,
            count,
            length,
            np.fromiter((h.stop_s for h in hyps), float, len(hyps)),
            s0,
            base,
            table[:, 0] + np.repeat(base, count),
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
        self.t = np.arange(params.points) * params.time_step

    def set_map(self, graph: LaneGraph | None) -> None:
        """New lanes invalidate every hypothesis; tracks restart their filters."""
        self.graph = graph
        self.tracks.clear()
        self._combos.clear()
        self._remaps.clear()

    # -- the cycle -----------------------------------------------------------------
    def step(self, objects: Sequence[TrackedObject], now: float) -> CycleResult:
        p = self.params
        rejected: list[tuple[int, str]] = []
        valid: list[int] = []
        seen: set[int] = set()
        cols: list[tuple[float, float, float, float]] = []
        isfinite = math.isfinite
        for i, o in enumerate(objects):
            row = (o.x, o.y, o.yaw, o.v)
            if not (isfinite(row[0]) and isfinite(row[1]) and isfinite(row[2])
                    and isfinite(row[3])):
                rejected.append((i, f"track {o.track_id}: non-finite pose or speed"))
            elif o.track_id in seen:
                rejected.append((i, f"track {o.track_id}: appears twice in one ObjectList"))
            else:
                seen.add(o.track_id)
                valid.append(i)
                cols.append(row)
        self.tracks = {k: tr for k, tr in self.tracks.items() if now - tr.stamp <= p.track_timeout}
        objs = [objects[i] for i in valid]
        n = len(objs)
        x, y, yaw, v = np.array(cols, float).reshape(n, 4).T.copy()
        yaw = wrap_angle(yaw)  # any finite yaw is legal on the wire; differences must stay finite
        prev = [self.tracks.get(o.track_id) for o in objs]
        dt = np.array([now - tr.stamp if tr is not None else 0.0 for tr in prev])
        seen_before = dt > 1e-6
        safe_dt = np.where(seen_before, dt, 1.0)
        a_obs = np.where(
            seen_before, (v - np.array([tr.v if tr else 0.0 for tr in prev])) / safe_dt, 0.0
        )
        yaw_rate = np.where(
            seen_before,
            wrap_angle(yaw - np.array([tr.yaw if tr else 0.0 for tr in prev])) / safe_dt,
            0.0,
        )

        per_agent = self._hypotheses(x, y, yaw, v)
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

        new_tracks: dict[int, _Track] = {o.track_id: _Track(now, o.v, o.yaw) for o in objs}
        finite = [True] * n
        results: dict[int, AgentPrediction] = {}
        if L:
            fin, batch = self._filter_input(
                lane_rows, per_agent, prev, x, y, yaw, v, a_obs, seen_before, dt, draws
            )
            out = self.filter(fin, draws)
            valid_mode = np.arange(out.probs.shape[1])[None, :] < fin.n_hyp[:, None]
            # A mode no particle holds moves at the agent's observed speed.
            v_mode = np.where(out.probs > 0.0, out.v_mode, fin.v_obs[:, None])[valid_mode]
            traj = self.trajectories(batch, v_mode)
            ok = np.isfinite(traj).all(axis=(1, 2))
            if not ok.all():
                for r in np.unique(np.repeat(np.arange(L), fin.n_hyp)[~ok]).tolist():
                    finite[lane_rows[r]] = False
            for r, k in enumerate(lane_rows):
                tr = new_tracks[objs[k].track_id]
                tr.keys = per_agent[k].keys
                tr.hyp, tr.pv, tr.pa = out.hyp[r], out.pv[r], out.pa[r]
            m = 0
            probs = out.probs.tolist()
            for r, k in enumerate(lane_rows):
                row = probs[r]
                modes = []
                for h, hy in enumerate(per_agent[k].hyps):
                    modes.append(ModePrediction(hy.kind, row[h], hy.lane_ids, traj[m]))
                    m += 1
                results[k] = AgentPrediction(
                    objs[k].track_id, valid[k], per_agent[k].lane_ids, tuple(modes)
                )
        cv_rows = [k for k in range(n) if k not in results]
        if cv_rows:
            cv = constant_turn_rate(
                x[cv_rows],
                y[cv_rows],
                yaw[cv_rows],
                v[cv_rows],
                np.clip(yaw_rate[cv_rows], -p.max_yaw_rate, p.max_yaw_rate),
                self.t,
            )
            for j, ok in zip(cv_rows, np.isfinite(cv).all(axis=(1, 2)).tolist(), strict=True):
                finite[j] = ok
            for j, k in enumerate(cv_rows):
                lane_ids = per_agent[k].lane_ids
                mode = ModePrediction("constant_velocity", 1.0, (), cv[j])
                results[k] = AgentPrediction(objs[k].track_id, valid[k], lane_ids, (mode,))
        # Tracks not in this list keep their state until track_timeout: a re-appearing
        # track continues its filter.
        self.tracks.update(new_tracks)
        agents = []
        for k in range(n):
            agent = results[k]
            if finite[k]:
                agents.append(agent)
            else:  # extreme but finite inputs (coordinates near 1e308) can overflow
                reason = f"track {agent.track_id}: prediction overflows (extreme values)"
                rejected.append((valid[k], reason))
        return CycleResult(agents, rejected)

    def _hypotheses(self, x: Array, y: Array, yaw: Array, v: Array) -> list[_AgentHyps]:
        """Per agent: associated lanes, hypotheses (deduplicated, at most max_modes) and where
        association puts the agent along each."""
        p = self.params
        n = len(x)
        if self.graph is None or n == 0:
            return [_AgentHyps((), [], (), []) for _ in range(n)]
        assoc = self.associate(x, y, yaw)
        bounds = np.searchsorted(assoc.agent, np.arange(n + 1)).tolist()
        reach = np.maximum(p.min_distance, np.maximum(v, 0.0) * p.horizon)
        bucket = np.ceil(np.maximum(assoc.s + reach[assoc.agent], 1.0) / p.distance_bucket).astype(
            np.int64
        )
        lanes, buckets, s_all = assoc.lane.tolist(), bucket.tolist(), assoc.s.tolist()
        out = []
        for k in range(n):
            lo, hi = bounds[k], bounds[k + 1]
            key = tuple(zip(lanes[lo:hi], buckets[lo:hi], strict=True))
            combo = self._combos.get(key)
            if combo is None:
                combo = self._combos[key] = self._combine(key)
            hyps, keys, cand, stop_s, ids = combo
            s = [s_all[lo + c] for c in cand]
            if stop_s is not None:  # drop stop modes whose line the agent has passed
                keep = [not (ss < si - 1.0) for ss, si in zip(stop_s, s, strict=True)]
                if not all(keep):
                    hyps = [h for h, kp in zip(hyps, keep, strict=True) if kp]
                    keys = tuple(h.key for h in hyps)
                    s = [si for si, kp in zip(s, keep, strict=True) if kp]
            out.append(_AgentHyps(ids, hyps, keys, s))
        return out

    def _combine(
        self, key: tuple[tuple[int, int], ...]
    ) -> tuple[
        list[Hypothesis], tuple[HypKey, ...], list[int], list[float] | None, tuple[str, ...]
    ]:
        """Hypotheses of an agent whose candidate lanes (best first) and reach buckets are ``key``:
        each future once, from the best candidate lane that yields it."""
        p = self.params
        found: dict[HypKey, tuple[Hypothesis, int]] = {}
        for c, (lane, nb) in enumerate(key):
            for h in self.graph.hypotheses(
                lane, nb * p.distance_bucket, bucket=p.distance_bucket, max_modes=p.max_modes
            ):
                # The same future seen from an overlapping lane (junction entry) is one mode.
                if not any(_compatible(f, h.key) for f in found):
                    found[h.key] = (h, c)
        items = list(found.values())[: p.max_modes]
        hyps = [h for h, _ in items]
        stop_s = [h.stop_s for h in hyps] if any(h.kind == "stop" for h in hyps) else None
        ids = self.graph.lane_ids([lane for lane, _ in key])
        return hyps, tuple(h.key for h in hyps), [c for _, c in items], stop_s, ids

    def _filter_input(
        self,
        rows: list[int],
        per_agent: list[_AgentHyps],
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
        n_hyp = np.array([len(per_agent[k].hyps) for k in rows], np.int64)
        H = int(n_hyp.max())
        lik = np.zeros((L, H))
        zeros_i, zeros_f = np.zeros(P, np.int64), np.zeros(P)
        hyp_rows, pv_rows, pa_rows = [], [], []
        fresh = np.zeros(L, bool)
        for r, k in enumerate(rows):
            tr = prev[k]
            keys = per_agent[k].keys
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
        hyp, pv, pa = np.stack(hyp_rows), np.stack(pv_rows), np.stack(pa_rows)
        # New tracks: particles spread uniformly over the hypotheses at the observed speed.
        uniform = np.minimum((draws.hyp * n_hyp[:, None]).astype(np.int64), n_hyp[:, None] - 1)
        v_rows = v[rows]
        hyp = np.where(fresh[:, None], uniform, hyp)
        pv = np.where(fresh[:, None], v_rows[:, None], pv)
        pa = np.where(fresh[:, None], 0.0, pa)
        hyps = [h for k in rows for h in per_agent[k].hyps]
        row_of_mode = np.repeat(np.arange(L), n_hyp)
        col = np.arange(int(n_hyp.sum())) - np.repeat(np.cumsum(n_hyp) - n_hyp, n_hyp)
        agents = np.asarray(rows)[row_of_mode]
        batch = PathBatch.of(hyps, np.array([s for k in rows for s in per_agent[k].starts]))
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
            a_obs[rows],
            seen[rows],
            dt[rows],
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
        v_exp = np.take_along_axis(f.v_exp, hyp, axis=1)
        a = (
            np.clip((v_exp - f.pv) / p.relax_time, -p.max_decel, p.max_accel)
            + p.accel_noise * d.accel
        )
        v = np.maximum(f.pv + a * f.dt[:, None] + p.speed_noise * d.speed, 0.0)
        w = np.take_along_axis(f.lik, hyp, axis=1)
        w = w * np.exp(-0.5 * ((v - f.v_obs[:, None]) / p.sigma_speed) ** 2)
        w = w * np.where(
            f.has_a[:, None], np.exp(-0.5 * ((a - f.a_obs[:, None]) / p.sigma_accel) ** 2), 1.0
        )
        total = w.sum(axis=1, keepdims=True)
        w = np.where(total > 0.0, w / np.where(total > 0.0, total, 1.0), 1.0 / P)
        flat = (np.arange(L)[:, None] * H + hyp).ravel()
        probs = np.bincount(flat, w.ravel(), L * H).reshape(L, H)
        vsum = np.bincount(flat, (w * v).ravel(), L * H).reshape(L, H)
        v_mode = np.where(probs > 0.0, vsum / np.where(probs > 0.0, probs, 1.0), 0.0)
        idx = systematic_resample(w, d.resample)
        take = lambda arr: np.take_along_axis(arr, idx, axis=1)  # noqa: E731
        return FilterOutput(probs, v_mode, take(hyp), take(v), take(a))

    def trajectories(self, batch: PathBatch, v: Array) -> Array:
        """(modes, points, 5) timed trajectories along each mode's path, all modes at once."""
        p = self.params
        t = self.t
        v0 = np.maximum(v, 0.0)
        decel = stopping_decel(v0, batch.stop_s - batch.s0, p.max_decel)
        t_stop = np.where(decel > 0.0, v0 / np.where(decel > 0.0, decel, 1.0), np.inf)
        tt = np.minimum(t[None, :], t_stop[:, None])
        s = batch.s0[:, None] + v0[:, None] * tt - 0.5 * decel[:, None] * tt**2
        vel = np.where(
            t[None, :] >= t_stop[:, None],
            0.0,
            np.maximum(v0[:, None] - decel[:, None] * t[None, :], 0.0),
        )
        end = batch.length[:, None]
        vel = np.where(s >= end, 0.0, vel)  # a dead end: the mode waits there
        s = np.clip(s, 0.0, end)
        # Modes side by side on one axis so that one interp serves them all.
        base, gs = batch.base, batch.gs
        q = (s + base[:, None]).ravel()
        out = np.empty(s.shape + (5,))
        out[..., 0] = t[None, :]
        out[..., 1] = np.interp(q, gs, batch.table[:, 1]).reshape(s.shape)
        out[..., 2] = np.interp(q, gs, batch.table[:, 2]).reshape(s.shape)
        out[..., 3] = wrap_angle(np.interp(q, gs, batch.table[:, 3]).reshape(s.shape))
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
    s, vt = batch.table[:, 0], batch.table[:, 4]
    start = np.repeat(batch.s0, batch.count)
    allowed = np.sqrt(vt**2 + 2.0 * comfort_decel * np.maximum(s - start, 0.0))
    behind = s < start
    behind[batch.first + batch.count - 1] = False  # the last point always counts: no empty groups
    return np.minimum.reduceat(np.where(behind, np.inf, allowed), batch.first)


# [m] behind and ahead of the associated position where the agent is looked for on a path:
# keeps a ring path that comes back near its start from matching the wrong lap.
POSE_WINDOW = (5.0, 25.0)


def fit_pose(
    batch: PathBatch, x: Array, y: Array, yaw: Array, window: tuple[float, float]
) -> tuple[Array, Array, Array]:
    """Project each mode's agent onto its path near ``batch.s0``: (s [m], distance [m], yaw
    difference [rad]) per mode. Only the segments overlapping the window are looked at."""
    tab = batch.table
    M = len(batch.count)
    gs = batch.gs
    last_seg = batch.first + batch.count - 2
    k_lo = np.searchsorted(gs, batch.base + batch.s0 - window[0], side="left") - 1
    k_hi = np.searchsorted(gs, batch.base + batch.s0 + window[1], side="right") - 1
    k_lo = np.clip(k_lo, batch.first, last_seg)
    k_hi = np.clip(k_hi, k_lo, last_seg)
    n = k_hi - k_lo + 1
    mode = np.repeat(np.arange(M), n)
    seg = np.repeat(k_lo, n) + np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    a, b = tab[seg], tab[seg + 1]
    dx, dy = b[:, 1] - a[:, 1], b[:, 2] - a[:, 2]
    px, py = x[mode] - a[:, 1], y[mode] - a[:, 2]
    t = np.clip((px * dx + py * dy) / np.maximum(dx * dx + dy * dy, 1e-12), 0.0, 1.0)
    d = np.hypot(px - t * dx, py - t * dy)
    start = np.cumsum(n) - n
    # First segment of each mode reaching the mode's minimum distance.
    hits = np.flatnonzero(d == np.repeat(np.minimum.reduceat(d, start), n))
    best = hits[np.searchsorted(hits, start)]
    s = a[best, 0] + t[best] * (b[best, 0] - a[best, 0])
    dyaw = wrap_angle(yaw - np.arctan2(dy[best], dx[best]))
    return s, d[best], dyaw


def systematic_resample(weights: Array, offsets: Array) -> NDArray[np.int64]:
    """Row-wise systematic resampling of ``(L, P)`` normalised weights, offsets ``(L,)`` in [0, 1).

    Index i of row r is the first j with ``(offsets[r] + i) / P < cumsum(weights[r])[j]``, as
    in filterpy's loop; computed by counting how many positions fall below each cumulative
    weight (the same up to a rounding tie at the last bit).
    """
    L, P = weights.shape
    below = np.clip(np.ceil(np.cumsum(weights, axis=1) * P - offsets[:, None]), 0, P)
    below[:, -1] = P  # every position is below the total, even if it rounds under 1
    counts = np.diff(below, axis=1, prepend=0.0).astype(np.int64)
    return np.repeat(np.tile(np.arange(P), L), counts.ravel()).reshape(L, P)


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
