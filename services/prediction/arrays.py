"""Array helpers the prediction cycle's modules share: clipping without numpy's dispatch
overhead, squares scaled in place, and an append-only column that grows by doubling."""

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def clip(a, lo, hi, out=None):
    """np.clip without its Python-level dispatch (several microseconds a call on small arrays)."""
    return np.minimum(np.maximum(a, lo, out=out), hi, out=out)


def scaled_square(a: Array, scale: float) -> Array:
    """(a / scale) ** 2, in place."""
    a /= scale
    a *= a
    return a


class Column:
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
