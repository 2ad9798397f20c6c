"""The predictor: one prediction cycle per ObjectList, its state (tracks, their particles,
the map's hypotheses and path tables) kept across cycles. No Zenoh, no clock: ``now`` is the
ObjectList stamp; pure given its inputs and seed.

A cycle, step by step: admission (admission.py), the tracks' observation (tracks.py), each
agent's lane hypotheses (hypotheses.py, from the lane graph's association in lanes.py), the
modes laid into the filter's tables with the particles carried over (filter_input.py,
remaps.py), the pose fit (pose_fit.py), the particle filter (particle_filter.py), the modes'
trajectories (trajectories.py, motion.py), and the result (results.py).

Per-agent Python work is kept off the cycle: an agent's hypotheses are one integer (a
variant in ``HypothesisSets``, looked up only when its candidate lanes or reach change),
tracks live in slot-indexed arrays (``Tracks``), every path met sits in one side-by-side
table (``PathTables``), and the result tuples are built by ``map`` over zipped columns.
The steps ``associate``, ``fit_pose``, ``expected_speeds``, ``filter`` and ``trajectories``
are methods so that the reference (reference.py) can replace each with its loops.
"""

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from giveway.schemas.v1 import MapLanes, StopLines, TrackedObject
from giveway.services.prediction.admission import Admitted, admit
from giveway.services.prediction.arrays import Array
from giveway.services.prediction.filter_input import carried_particles, filter_input, lane_modes
from giveway.services.prediction.hypotheses import HypothesisSets, agent_variants
from giveway.services.prediction.lanes import Association, LaneGraph
from giveway.services.prediction.motion import expected_speeds
from giveway.services.prediction.params import PredictionParams
from giveway.services.prediction.particle_filter import (
    Draws,
    FilterInput,
    FilterOutput,
    draw,
    normal_quantiles,
    particle_filter,
)
from giveway.services.prediction.path_tables import PathBatch, PathTables
from giveway.services.prediction.pose_fit import POSE_WINDOW, fit_pose
from giveway.services.prediction.remaps import Remaps
from giveway.services.prediction.results import (
    AgentPrediction,
    CycleResult,
    cv_predictions,
    lane_predictions,
    without,
)
from giveway.services.prediction.signals import SignalEvidence
from giveway.services.prediction.tracks import Observation, Tracks, TrackView
from giveway.services.prediction.trajectories import lane_trajectories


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
        self._remaps = Remaps(self.sets.keysets)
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
        self._tracks = Tracks(self.params.particles, self.params.max_candidate_lanes)

    @property
    def tracks(self) -> TrackView:
        return TrackView(self._tracks)

    # -- the cycle -----------------------------------------------------------------
    def step(self, objects: Sequence[TrackedObject], now: float) -> CycleResult:
        p = self.params
        admitted = admit(objects)
        tracks = self._tracks
        tracks.expire(now, p.track_timeout)
        if not tracks.slot:
            # An empty scene restarts the random stream, as a new map does: what a scene's
            # traffic gets does not depend on the scenes before it (nor on how long ago).
            self.rng = np.random.default_rng(p.seed)
        slots = tracks.slots(admitted.ids, now)
        obs = tracks.observe(slots, admitted.cols, now)
        vid, assoc_s, first = self._hypotheses(obs, slots)
        n_hyp = self.sets.count.data[vid]
        at = (n_hyp > 0).nonzero()[0]  # lane-following agents
        draws = draw(self.rng, self._normal, len(at), p.particles)
        n = len(admitted.ids)
        results: list[AgentPrediction | None] = [None] * n
        bad: list[int] = []  # agents whose prediction overflowed
        keysets = np.full(n, -1, np.int64)  # -1: no particles (constant velocity)
        if len(at):
            bad += self._lane_agents(
                results, at=at, vid=vid, slots=slots, obs=obs, assoc_s=assoc_s, first=first, draws=draws,
                admitted=admitted,
            )
            keysets[at] = self.sets.keyset.data[vid[at]]
        if len(at) < n:
            cv = (n_hyp == 0).nonzero()[0]
            yaw_rate = tracks.yaw_rates(obs, slots, cv, p.max_yaw_rate)
            bad += cv_predictions(
                results, cv=cv, obs=obs, yaw_rate=yaw_rate, t=self.t, vid=vid, agent_lanes=self.sets.agent_lanes,
                ids=admitted.ids, valid=admitted.valid,
            )
        # Tracks not in this list keep their state until track_timeout: a re-appearing
        # track continues its filter.
        tracks.update(slots, obs, now, keysets)
        if not bad:
            return CycleResult(results, admitted.rejected)
        return without(results, set(bad), admitted.valid, admitted.rejected)

    def _hypotheses(
        self, obs: Observation, slots: NDArray[np.int64]
    ) -> tuple[NDArray[np.int64], Array, NDArray[np.int64]]:
        """Per agent: its variant (see HypothesisSets) and its first association row; plus
        every association's arc length [m]."""
        n = len(slots)
        if self.graph is None or n == 0:
            return np.full(n, self.sets.empty, np.int64), np.zeros(0), np.zeros(n + 1, np.int64)
        assoc = self.associate(obs.x, obs.y, obs.yaw)
        return agent_variants(assoc, sets=self.sets, tracks=self._tracks, slots=slots, v=obs.v, params=self.params)

    def _lane_agents(
        self,
        results: list[AgentPrediction | None],
        *,
        at: NDArray[np.int64],
        vid: NDArray[np.int64],
        slots: NDArray[np.int64],
        obs: Observation,
        assoc_s: Array,
        first: NDArray[np.int64],
        draws: Draws,
        admitted: Admitted,
    ) -> list[int]:
        """The filter and the trajectories of the lane-following agents ``at`` into
        ``results``; the agents that overflowed."""
        sets, tracks = self.sets, self._tracks
        var, sl = vid[at], slots[at]
        n_hyp = sets.count.data[var]
        particles = carried_particles(
            tracks, slots=sl, keyset=sets.keyset.data[var], n_hyp=n_hyp, v_obs=obs.v[at], seen=obs.seen[at],
            draws=draws, remaps=self._remaps, rng=self.rng,
        )
        batch = lane_modes(sets, self._paths, at=at, vid=var, assoc_s=assoc_s, first=first)
        agent = batch.agent
        batch.s0, dist, dyaw, batch.row = self.fit_pose(batch, obs.x[agent], obs.y[agent], obs.yaw[agent])
        fin = filter_input(
            batch, at=at, n_hyp=n_hyp, obs=obs, particles=particles, dist=dist, dyaw=dyaw,
            expected=self.expected_speeds(batch), evidence=self._signals,
            signals=[admitted.sides[k] for k in at.tolist()], params=self.params,
        )
        out = self.filter(fin, draws)
        bad = lane_predictions(
            results, at=at, fin=fin, out=out, batch=batch, trajectories=self.trajectories,
            ids=admitted.ids, valid=admitted.valid,
        )
        tracks.hyp[sl], tracks.pv[sl], tracks.pa[sl] = out.hyp, out.pv, out.pa
        return bad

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
        return fit_pose(batch, x, y, yaw, window=POSE_WINDOW)

    def filter(self, f: FilterInput, d: Draws) -> FilterOutput:
        """Rejuvenate, predict, weight, resample: all tracks at once."""
        return particle_filter(f, d, params=self.params)

    def trajectories(self, batch: PathBatch, v: Array) -> Array:
        """(modes, points, 5) timed trajectories along each mode's path, all modes at once."""
        p = self.params
        return lane_trajectories(batch, v, t=self.t, time_step=p.time_step, max_decel=p.max_decel)


def build_graph(lanes: MapLanes, stop_lines: StopLines | None, params: PredictionParams) -> LaneGraph:
    """The lane graph with the grid and classification settings of ``params``."""
    return LaneGraph(
        lanes,
        stop_lines,
        cell=params.grid_cell,
        max_lat_accel=params.max_lat_accel,
        forward_heading=params.forward_heading,
        branch_heading_distance=params.branch_heading_distance,
    )
