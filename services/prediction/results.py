"""The cycle's result: its types, and each agent's prediction assembled from its modes'
probabilities and trajectories (lane modes from the filter, a constant-turn-rate mode for an
agent off every lane), less the agents whose prediction overflowed."""

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from itertools import repeat
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from giveway.services.prediction.arrays import Array
from giveway.services.prediction.motion import constant_turn_rate
from giveway.services.prediction.particle_filter import FilterInput, FilterOutput
from giveway.services.prediction.path_tables import PathBatch
from giveway.services.prediction.tracks import Observation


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


def _tuples(cls: type, columns: Iterator[tuple]) -> Iterator:
    """``cls`` (a NamedTuple) of each row of ``columns``, built in C: tuple.__new__ skips the
    class's Python-level __new__, and map() builds a cycle's hundreds without a Python loop."""
    return map(tuple.__new__, repeat(cls), columns)


def lane_predictions(
    results: list[AgentPrediction | None],
    *,
    at: NDArray[np.int64],
    fin: FilterInput,
    out: FilterOutput,
    batch: PathBatch,
    trajectories: Callable[[PathBatch, Array], Array],
    ids: list[int],
    valid: list[int],
) -> list[int]:
    """Trajectories of the lane agents ``at`` into ``results``; the agents that overflowed.
    ``ids``, ``valid``: every admitted agent's track id and input index."""
    # A mode no particle holds moves at the agent's observed speed.
    probs = out.probs.take(batch.cell)
    v_obs = fin.v_obs.take(batch.cell // out.probs.shape[1])
    v_mode = np.where(probs > 0.0, out.v_mode.take(batch.cell), v_obs)
    traj = trajectories(batch, v_mode)
    bad = []
    # The paths' points are finite, and so is every product in trajectories for a speed
    # under 1e100 m/s from a finite s0: only otherwise can a point overflow.
    plain = (np.abs(v_mode) < 1e100).all() and np.isfinite(batch.s0).all()
    if not plain and not np.isfinite(traj.sum()):  # one sum is cheaper than a mask of all
        ok = np.isfinite(traj).all(axis=(1, 2))
        bad = at[np.unique(np.repeat(np.arange(len(at)), fin.n_hyp)[~ok])].tolist()
    agents = _lane_results(batch, at=at, n_hyp=fin.n_hyp, probs=probs, traj=traj, ids=ids, valid=valid)
    if len(at) == len(results):
        results[:] = agents
    else:
        for k, agent in zip(at.tolist(), agents, strict=True):
            results[k] = agent
    return bad


def _lane_results(
    batch: PathBatch,
    *,
    at: NDArray[np.int64],
    n_hyp: NDArray[np.int64],
    probs: Array,
    traj: Array,
    ids: list[int],
    valid: list[int],
) -> list[AgentPrediction]:
    """The lane-following agents' predictions, modes in their variant's order (``batch.pos``:
    each mode's place in the variants' columns)."""
    sets, pos = batch.sets, batch.pos
    kinds, lanes = sets.kind.data.take(pos).tolist(), sets.lane_ids.data.take(pos).tolist()
    modes = tuple(_tuples(ModePrediction, zip(kinds, probs.tolist(), lanes, list(traj), strict=True)))
    ends = n_hyp.cumsum()
    per_agent = map(modes.__getitem__, map(slice, (ends - n_hyp).tolist(), ends.tolist()))
    if len(at) == len(ids):  # every agent on a lane, the usual case: no reordering
        agent_ids, indices = ids, valid
    else:
        rows = at.tolist()
        agent_ids, indices = map(ids.__getitem__, rows), map(valid.__getitem__, rows)
    agents = zip(agent_ids, indices, map(sets.agent_lanes.__getitem__, batch.variants), per_agent, strict=True)
    return list(_tuples(AgentPrediction, agents))


def cv_predictions(
    results: list[AgentPrediction | None],
    *,
    cv: NDArray[np.int64],
    obs: Observation,
    yaw_rate: Array,
    t: Array,
    vid: NDArray[np.int64],
    agent_lanes: list[tuple[str, ...]],
    ids: list[int],
    valid: list[int],
) -> list[int]:
    """Constant-turn-rate modes of the agents ``cv`` (off every lane) at the times ``t`` into
    ``results``; the agents that overflowed. ``vid``: every agent's variant, whose candidate
    lane ids are in ``agent_lanes``."""
    traj = constant_turn_rate(obs.x[cv], obs.y[cv], obs.yaw[cv], obs.v[cv], omega=yaw_rate, t=t)
    rows = cv.tolist()
    for j, k in enumerate(rows):
        mode = ModePrediction("constant_velocity", 1.0, (), traj[j])
        results[k] = AgentPrediction(ids[k], valid[k], agent_lanes[vid[k]], (mode,))
    finite = np.isfinite(traj).all(axis=(1, 2)).tolist()
    return [k for k, ok in zip(rows, finite, strict=True) if not ok]


def without(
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
