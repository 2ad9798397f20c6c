"""The reference implementation: the core's per-agent, per-mode, per-particle and per-point
steps written as straightforward Python loops (association per agent and nearby segment,
pose fit and expected speed per mode, the particle filter per particle with filterpy's own
systematic resampling, trajectories per point), each mode walking its own path table rather
than the core's side-by-side tables.

It shares with the core what is a data structure, not a loop: the spatial index that lists
the map segments near each agent (``LaneGraph.nearby_segments``) and the hypotheses (the
lane-graph search and its cache). It consumes the very same random draws, so both produce
the same output up to float rounding; the benchmark times the two against each other and a
unit test checks they agree.
"""

import bisect
import math
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
from filterpy.monte_carlo import resampling

from giveway.services.prediction.lanes import Association
from giveway.services.prediction.particle_filter import Draws, FilterInput, FilterOutput
from giveway.services.prediction.path_tables import PathBatch
from giveway.services.prediction.pose_fit import POSE_WINDOW
from giveway.services.prediction.predictor import Predictor


@contextmanager
def _offset(u: float) -> Iterator[None]:
    """filterpy draws its offset from the global np.random; hand it the seeded one instead."""
    original = resampling.random
    resampling.random = lambda: u
    try:
        yield
    finally:
        resampling.random = original


def _wrap(angle: float) -> float:
    return angle - math.floor((angle + math.pi) / (2.0 * math.pi)) * 2.0 * math.pi


class ReferencePredictor(Predictor):
    def associate(self, x: np.ndarray, y: np.ndarray, yaw: np.ndarray) -> Association:
        """Per agent, each nearby lane's best segment (least cost = distance / assoc_distance
        + |heading difference| / assoc_heading, both within their limits; the first of equal
        ones), lanes best first (equal costs: lower lane index first), at most
        max_candidate_lanes of them."""
        p, g = self.params, self.graph
        max_d, max_h = p.assoc_distance, p.assoc_heading
        agent_of, seg_of = g.nearby_segments(np.asarray(x, float), np.asarray(y, float), max_d)
        per_agent: list[dict[int, tuple]] = [{} for _ in range(len(x))]
        for a, sg in zip(agent_of.tolist(), seg_of.tolist(), strict=True):
            ax, ay = float(g.seg_a[sg, 0]), float(g.seg_a[sg, 1])
            dx, dy = float(g.seg_b[sg, 0]) - ax, float(g.seg_b[sg, 1]) - ay
            length = float(g.seg_len[sg])
            ex, ey = float(x[a]) - ax, float(y[a]) - ay
            t = min(max((ex * dx + ey * dy) / max(length**2, 1e-12), 0.0), 1.0)
            ex, ey = ex - t * dx, ey - t * dy
            d2 = ex * ex + ey * ey
            dyaw = _wrap(float(yaw[a]) - float(g.seg_yaw[sg]))
            if d2 > max_d**2 or abs(dyaw) > max_h:
                continue
            dist = math.sqrt(d2)
            cost = dist / max_d + abs(dyaw) / max_h
            lane = int(g.seg_lane[sg])
            kept = per_agent[a].get(lane)
            if kept is None or cost < kept[0]:
                per_agent[a][lane] = (cost, float(g.seg_s0[sg]) + t * length, dist, dyaw)
        rows = [
            (a, lane, s, dist, dyaw)
            for a, lanes in enumerate(per_agent)
            for lane, (_, s, dist, dyaw) in sorted(lanes.items(), key=lambda kv: (kv[1][0], kv[0]))[
                : p.max_candidate_lanes
            ]
        ]
        agent, lane, s, dist, dyaw = (list(c) for c in zip(*rows, strict=True)) if rows else ([],) * 5
        return Association(
            np.array(agent, np.int64), np.array(lane, np.int64), np.array(s), np.array(dist), np.array(dyaw)
        )

    def fit_pose(
        self, batch: PathBatch, x: np.ndarray, y: np.ndarray, yaw: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per mode: the nearest point of its path's segments within POSE_WINDOW of ``s0``
        (the first of equally near ones), its arc length, distance and yaw difference, and
        the segment's first row in the core's tables (``batch.first`` + the segment)."""
        behind, ahead = POSE_WINDOW
        M = len(batch.hyps)
        s_fit, dist, dyaw = np.zeros(M), np.zeros(M), np.zeros(M)
        row = np.zeros(M, np.int64)
        for m, h in enumerate(batch.hyps):
            s_col, x_col, y_col = (h.table[:, c].tolist() for c in range(3))
            n, s0 = len(s_col), float(batch.s0[m])
            px, py = float(x[m]), float(y[m])
            lo = min(max(bisect.bisect_left(s_col, s0 - behind) - 1, 0), n - 2)
            hi = min(max(bisect.bisect_right(s_col, s0 + ahead) - 1, lo), n - 2)
            best_d2, best = math.inf, (lo, 0.0, 0.0, 0.0)
            for k in range(lo, hi + 1):
                dx, dy = x_col[k + 1] - x_col[k], y_col[k + 1] - y_col[k]
                ex, ey = px - x_col[k], py - y_col[k]
                t = min(max((ex * dx + ey * dy) / max(dx * dx + dy * dy, 1e-12), 0.0), 1.0)
                ex, ey = ex - t * dx, ey - t * dy
                d2 = ex * ex + ey * ey
                if d2 < best_d2:
                    best_d2, best = d2, (k, t, dx, dy)
            k, t, dx, dy = best
            s_fit[m] = s_col[k] + t * (s_col[k + 1] - s_col[k])
            dist[m] = math.sqrt(best_d2)
            dyaw[m] = _wrap(float(yaw[m]) - math.atan2(dy, dx))
            row[m] = int(batch.first[m]) + k
        return s_fit, dist, dyaw, row

    def expected_speeds(self, batch: PathBatch) -> np.ndarray:
        """Per mode: the fastest a driver at ``s0`` can go and still brake at comfort_decel
        to every target speed at or after it."""
        decel = self.params.comfort_decel
        out = np.zeros(len(batch.hyps))
        for m, h in enumerate(batch.hyps):
            s_col, v_col = h.table[:, 0].tolist(), h.table[:, 4].tolist()
            s0, k = float(batch.s0[m]), int(batch.row[m] - batch.first[m])
            first_ahead = k if s_col[k] >= s0 else k + 1
            room = min(v * v + 2.0 * decel * s for s, v in zip(s_col[first_ahead:], v_col[first_ahead:], strict=True))
            out[m] = math.sqrt(max(room - 2.0 * decel * s0, 0.0))
        return out

    def filter(self, f: FilterInput, d: Draws) -> FilterOutput:
        p = self.params
        L, P = f.hyp.shape
        H = f.lik.shape[1]
        probs = np.zeros((L, H))
        v_mode = np.zeros((L, H))
        hyp_out = np.zeros((L, P), np.int64)
        v_out = np.zeros((L, P))
        a_out = np.zeros((L, P))
        for r in range(L):
            n = int(f.n_hyp[r])
            hs, vs, accs, ws = [], [], [], []
            for i in range(P):
                h = int(f.hyp[r, i])
                if d.rejuvenate[r, i] < p.rejuvenation:
                    h = min(int(d.hyp[r, i] * n), n - 1)
                a = (f.v_exp[r, h] - f.pv[r, i]) / p.relax_time
                a = min(max(a, -p.max_decel), p.max_accel) + p.accel_noise * d.accel[r, i]
                v = max(f.pv[r, i] + a * f.dt[r] + p.speed_noise * d.speed[r, i], 0.0)
                w = f.lik[r, h] * math.exp(-0.5 * ((v - f.v_obs[r]) / p.sigma_speed) ** 2)
                if f.has_a[r]:
                    w *= math.exp(-0.5 * ((a - f.a_obs[r]) / p.sigma_accel) ** 2)
                hs.append(h)
                vs.append(v)
                accs.append(a)
                ws.append(w)
            total = sum(ws)
            ws = [w / total for w in ws] if total > 0.0 else [1.0 / P] * P
            vsum = [0.0] * H
            for h, v, w in zip(hs, vs, ws, strict=True):
                probs[r, h] += w
                vsum[h] += w * v
            for h in range(H):
                v_mode[r, h] = vsum[h] / probs[r, h] if probs[r, h] > 0.0 else 0.0
            with _offset(float(d.resample[r])):
                idx = resampling.systematic_resample(ws)
            for i, j in enumerate(idx):
                hyp_out[r, i], v_out[r, i], a_out[r, i] = hs[j], vs[j], accs[j]
        return FilterOutput(probs, v_mode, hyp_out, v_out, a_out)

    def trajectories(self, batch: PathBatch, v: np.ndarray) -> np.ndarray:
        p = self.params
        out = np.empty((len(batch.hyps), len(self.t), 5))
        for m, h in enumerate(batch.hyps):
            s_col, x_col, y_col, yaw_col = (h.table[:, c].tolist() for c in range(4))
            n, length, s0 = len(s_col), s_col[-1], float(batch.s0[m])
            v0 = max(float(v[m]), 0.0)
            dist = float(batch.stop_s[m]) - s0
            if not math.isfinite(dist):
                decel = 0.0
            elif dist <= 0.5:
                decel = p.max_decel
            else:
                decel = min(v0 * v0 / (2.0 * dist), p.max_decel)
            t_stop = v0 / decel if decel > 0.0 else math.inf
            going = not math.isfinite(dist) and v0 > 1e-3
            profile = _profile(s_col, h.table[:, 4].tolist(), s0, v0, p.comfort_decel) if going else []
            seg = 0  # the profile's segment at time t: times only grow
            for j, t in enumerate(self.t.tolist()):
                if going:
                    while seg < len(profile) - 1 and t >= profile[seg + 1][0]:
                        seg += 1
                    s, vel = _profiled(profile[seg], t, v0, p.comfort_decel, length)
                else:
                    tt = min(t, t_stop)
                    s = s0 + v0 * tt - 0.5 * decel * tt * tt
                    vel = 0.0 if t >= t_stop else max(v0 - decel * t, 0.0)
                if s >= length:
                    vel = 0.0
                s = min(max(s, 0.0), length)
                k = min(max(bisect.bisect_right(s_col, s) - 1, 0), n - 2)
                frac = (s - s_col[k]) / (s_col[k + 1] - s_col[k])
                yaw = yaw_col[k] + frac * (yaw_col[k + 1] - yaw_col[k])
                out[m, j] = (
                    t,
                    x_col[k] + frac * (x_col[k + 1] - x_col[k]),
                    y_col[k] + frac * (y_col[k + 1] - y_col[k]),
                    (yaw + math.pi) % (2.0 * math.pi) - math.pi,
                    vel,
                )
        return out


def _profile(s_col: list[float], v_target: list[float], s0: float, v0: float, decel: float) -> list[tuple]:
    """Per segment of a path from ``s0`` on: (start time, start s, end s, constant-speed time,
    speed where braking starts, speed at the end, speed bound B) for a driver keeping ``v0``
    but braking at ``decel`` so as to be at most the target speed at every point ahead."""
    bounds = [0.0] * len(s_col)  # the least v_target^2 + 2 decel s at or after each point
    lowest = math.inf
    for j in range(len(s_col) - 1, -1, -1):
        lowest = min(lowest, v_target[j] ** 2 + 2.0 * decel * s_col[j])
        bounds[j] = lowest
    segments = []
    t = 0.0
    for k in range(len(s_col) - 1):
        bound = bounds[k + 1]
        sa, sb = max(s_col[k], s0), max(s_col[k + 1], s0)
        c_end = min(max((bound - v0 * v0) / (2.0 * decel), sa), sb)
        t_const = (c_end - sa) / v0
        v_brake = math.sqrt(max(bound - 2.0 * decel * c_end, 0.0))
        v_end = math.sqrt(max(bound - 2.0 * decel * sb, 0.0))
        segments.append((t, sa, sb, t_const, v_brake, v_end, bound))
        t += t_const + (v_brake - v_end) / decel
    segments.append((t, None, None, 0.0, 0.0, 0.0, 0.0))  # the path's end
    return segments


def _profiled(segment: tuple, t: float, v0: float, decel: float, length: float) -> tuple[float, float]:
    """Arc length and speed at time ``t`` within one segment of a ``_profile``."""
    t0, sa, sb, t_const, v_brake, v_end, bound = segment
    if sa is None:  # past the path's end
        return length, 0.0
    tau = t - t0
    if tau <= t_const + 1e-9:
        return min(sa + v0 * tau, sb), v0
    v = max(v_brake - decel * (tau - t_const), v_end)
    return min((bound - v * v) / (2.0 * decel), sb), v
