"""Each agent's lane hypotheses as one integer, its variant: the hypotheses of its candidate
lanes and reach (its combination), less the stop modes whose line it has passed. Combinations
and variants are built once and looked up afterwards; a track remembers its combination while
its candidate lanes and reach buckets stay the same."""

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from giveway.services.prediction.arrays import Array, Column
from giveway.services.prediction.lanes import Association, HypKey, Hypothesis, LaneGraph
from giveway.services.prediction.params import PredictionParams
from giveway.services.prediction.path_tables import PathTables
from giveway.services.prediction.tracks import Tracks


def compatible(old: HypKey, new: HypKey) -> bool:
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
        self.base, self.has_stop = Column(np.int64), Column(bool)
        self._variant_ids: dict[tuple[int, bytes], int] = {}
        self._keyset_ids: dict[tuple[HypKey, ...], int] = {}
        self.keysets: list[tuple[HypKey, ...]] = []
        # Per variant: its hypotheses, the agent's candidate lane ids.
        self.hyps: list[tuple[Hypothesis, ...]] = []
        self.agent_lanes: list[tuple[str, ...]] = []
        self.start, self.count, self.keyset = Column(np.int64), Column(np.int64), Column(np.int64)
        # Per mode of every variant: row in the path tables, candidate it starts on, kind and
        # lane ids (objects, gathered for the results like the rest).
        self.rows, self.cand = Column(np.int64), Column(np.int64)
        self.kind, self.lane_ids = Column(object), Column(object)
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
                if not any(compatible(f, h.key) for f in found):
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


def agent_variants(
    assoc: Association,
    *,
    sets: HypothesisSets,
    tracks: Tracks,
    slots: NDArray[np.int64],
    v: Array,
    params: PredictionParams,
) -> tuple[NDArray[np.int64], Array, NDArray[np.int64]]:
    """Per agent (its track in ``slots``, its speed ``v``): its variant and its first row in
    ``assoc``; plus every association's arc length [m]."""
    p = params
    n = len(slots)
    first = assoc.agent.searchsorted(np.arange(n + 1))
    reach = np.maximum(p.min_distance, np.maximum(v, 0.0) * p.horizon)
    bucket = np.ceil(np.maximum(assoc.s + reach[assoc.agent], 1.0) / p.distance_bucket).astype(np.int64)
    combo = _combinations(assoc, first=first, bucket=bucket, slots=slots, sets=sets, tracks=tracks)
    return sets.narrowed(combo, assoc.s, first), assoc.s, first


def _combinations(
    assoc: Association,
    *,
    first: NDArray[np.int64],
    bucket: NDArray[np.int64],
    slots: NDArray[np.int64],
    sets: HypothesisSets,
    tracks: Tracks,
) -> NDArray[np.int64]:
    """Combination id of each agent. An agent's candidate lanes and buckets change only
    every few metres, so agents whose signature is the one their track remembers keep its
    combination; only the others are looked up (and remembered)."""
    C = sets.params.max_candidate_lanes
    n = len(slots)
    # Row k: agent k's candidate lanes, then their buckets (-1 where it has fewer).
    cell = np.arange(len(assoc.agent)) + (assoc.agent * (2 * C) - first[assoc.agent])
    signature = np.full(n * 2 * C, -1, np.int64)
    signature[cell], signature[cell + C] = assoc.lane, bucket
    signature = signature.reshape(n, 2 * C)
    combo = tracks.combo[slots]
    changed = ((combo < 0) | (signature != tracks.signature.take(slots, axis=0)).any(axis=1)).nonzero()[0]
    if len(changed):
        lanes, buckets, bounds = assoc.lane.tolist(), bucket.tolist(), first.tolist()
        combo[changed] = [
            sets.combination(tuple(lanes[bounds[k] : bounds[k + 1]]), tuple(buckets[bounds[k] : bounds[k + 1]]))
            for k in changed.tolist()
        ]
        at = slots[changed]
        tracks.signature[at], tracks.combo[at] = signature[changed], combo[changed]
    return combo
