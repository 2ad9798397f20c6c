"""Remaps of particles between hypothesis keysets: when an agent's hypotheses change (a lane
further on, a split entering its reach), each particle moves to a new hypothesis compatible
with its old one. Every (old, new) keyset pair's table is computed once and kept, up to
REMAP_CACHE_LIMIT pairs."""

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from giveway.services.prediction.arrays import Array, Column
from giveway.services.prediction.hypotheses import compatible
from giveway.services.prediction.lanes import HypKey


def remap_table(
    old: Sequence[HypKey], new: Sequence[HypKey]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """For each old hypothesis, the new ones compatible with it (padded) and how many."""
    table = np.zeros((len(old), len(new)), np.int64)
    count = np.zeros(len(old), np.int64)
    for i, ko in enumerate(old):
        cands = [j for j, kn in enumerate(new) if compatible(ko, kn)]
        table[i, : len(cands)] = cands
        count[i] = len(cands)
    return table, count


# Pairs a Remaps keeps before it forgets them all: a long drive through a large map meets
# ever new pairs, and their tables would otherwise grow without end.
REMAP_CACHE_LIMIT = 20_000


class Remaps:
    """Every remap_table met, flattened into one column: per (old, new) keyset pair, how many new
    hypotheses each old one is compatible with, then the padded table row after row. The
    particles of all tracks whose keyset changed then move with one gather, whatever their
    pairs, instead of a padded table assembled per cycle."""

    def __init__(self, keysets: list[tuple[HypKey, ...]]) -> None:
        self.keysets = keysets  # HypothesisSets.keysets, which grows
        self.flat = Column(np.int64)
        self.at: dict[tuple[int, int], tuple[int, int, int]] = {}  # counts' and table's offsets, width

    def bound(self) -> None:
        """Forget every pair once there are very many (call before a cycle's locate calls)."""
        if len(self.at) > REMAP_CACHE_LIMIT:
            self.at.clear()
            self.flat = Column(np.int64)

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
