"""The particle filter's input for one cycle's lane-following agents: their modes laid into
the filter's (agent, hypothesis) tables, their particles as the tracks left them (moved to
this cycle's hypotheses), each hypothesis' pose consistency (with the turn indicators'
evidence) and the speed a driver on it has here."""

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from giveway.services.prediction.arrays import Array
from giveway.services.prediction.hypotheses import HypothesisSets
from giveway.services.prediction.params import PredictionParams
from giveway.services.prediction.particle_filter import Draws, FilterInput
from giveway.services.prediction.path_tables import PathBatch, PathTables
from giveway.services.prediction.remaps import Remaps
from giveway.services.prediction.signals import SignalEvidence
from giveway.services.prediction.tracks import Observation, Tracks

Particles = tuple[NDArray[np.int64], Array, Array]  # (L, P) hypothesis, speed, acceleration


def lane_modes(
    sets: HypothesisSets,
    paths: PathTables,
    *,
    at: NDArray[np.int64],
    vid: NDArray[np.int64],
    assoc_s: Array,
    first: NDArray[np.int64],
) -> PathBatch:
    """Every mode of the lane agents ``at`` (their variants ``vid``), at the association's arc
    length on the candidate lane it starts on (``assoc_s``, each agent's first row ``first``),
    with its cell in the filter's (L, H) tables, its place in the variants' columns and its
    agent."""
    L = len(at)
    n_hyp = sets.count.data[vid]
    H = int(n_hyp.max())
    start = n_hyp.cumsum() - n_hyp
    mode = np.arange(int(n_hyp.sum()))
    cell = mode + (np.arange(0, L * H, H) - start).repeat(n_hyp)
    pos = mode + (sets.start.data[vid] - start).repeat(n_hyp)
    agents = at.repeat(n_hyp)
    batch = paths.batch(sets, vid.tolist(), sets.rows.data[pos], assoc_s[sets.cand.data[pos] + first[agents]])
    batch.cell, batch.pos, batch.agent = cell, pos, agents
    return batch


def carried_particles(
    tracks: Tracks,
    *,
    slots: NDArray[np.int64],
    keyset: NDArray[np.int64],
    n_hyp: NDArray[np.int64],
    v_obs: Array,
    seen: NDArray[np.bool_],
    draws: Draws,
    remaps: Remaps,
    rng: np.random.Generator,
) -> Particles:
    """The lane agents' particles (hypothesis, speed, acceleration) as their tracks left
    them, moved to this cycle's hypotheses (their ``keyset``); new filters spread uniformly
    over them. Tracks whose keyset changed draw a row of uniforms each from ``rng``."""
    old = tracks.keyset[slots]
    hyp, pv, pa = tracks.hyp.take(slots, axis=0), tracks.pv.take(slots, axis=0), tracks.pa.take(slots, axis=0)
    fresh = (old < 0) | ~seen
    moved = (~fresh & (old != keyset)).nonzero()[0]
    if len(moved):
        remaps.bound()
        where = list(map(remaps.locate, old[moved].tolist(), keyset[moved].tolist()))
        u = rng.random((len(moved), hyp.shape[1]))
        hyp[moved] = remaps.move(where, n_hyp[moved], hyp[moved], u)
    if fresh.any():
        uniform = np.minimum((draws.hyp * n_hyp[:, None]).astype(np.int64), n_hyp[:, None] - 1)
        hyp = np.where(fresh[:, None], uniform, hyp)
        pv = np.where(fresh[:, None], v_obs[:, None], pv)
        pa = np.where(fresh[:, None], 0.0, pa)
    return hyp, pv, pa


def filter_input(
    batch: PathBatch,
    *,
    at: NDArray[np.int64],
    n_hyp: NDArray[np.int64],
    obs: Observation,
    particles: Particles,
    dist: Array,
    dyaw: Array,
    expected: Array,
    evidence: SignalEvidence | None,
    signals: Sequence[int],
    params: PredictionParams,
) -> FilterInput:
    """The filter's input for the lane agents ``at`` (``n_hyp`` modes each) from their modes
    ``batch`` (pose fitted: each mode's distance ``dist`` [m] and yaw difference ``dyaw``
    [rad] to its path, the speed ``expected`` [m/s] there), their indicators' sides
    ``signals`` (SIDE, 0: no evidence) and their carried ``particles``."""
    p = params
    sets, cell = batch.sets, batch.cell
    L, H = len(at), int(n_hyp.max())
    lik = np.zeros(L * H)
    lik[cell] = np.exp(-0.5 * (dist / p.sigma_pose) ** 2 - 0.5 * (dyaw / p.sigma_heading) ** 2)
    if evidence is not None and any(signals):
        lik[cell] *= evidence.factors(list(map(sets.hyps.__getitem__, batch.variants)), batch.s0, signals)
    # Drivers keep their speed unless a curve, a lower limit or a line ahead makes them slow.
    v_exp = np.zeros(L * H)
    v_exp[cell] = np.minimum(expected, np.maximum(obs.v[batch.agent], 0.0))
    hyp, pv, pa = particles
    return FilterInput(
        n_hyp,
        lik.reshape(L, H),
        v_exp.reshape(L, H),
        np.maximum(obs.v[at], 0.0),
        obs.a_obs[at],
        obs.seen[at],
        obs.dt[at],
        hyp,
        pv,
        pa,
    )
