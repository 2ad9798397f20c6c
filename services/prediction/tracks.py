"""Track storage: every track's state in slot-indexed arrays (last observation, particles,
the combination its hypotheses came from), what a cycle's observation adds to it, and a
read-only view by track id."""

from collections.abc import Iterator, Mapping
from itertools import repeat
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from giveway.geometry import wrap_angle
from giveway.services.prediction.arrays import Array, clip


class TrackState(NamedTuple):
    """One track's filter as ``Predictor.tracks`` shows it (the particle arrays are views of
    the live state); no particles while it has no lane."""

    stamp: float
    v: float  # [m/s] last observed
    yaw: float  # [rad] last observed
    hyp: NDArray[np.int64] | None
    pv: Array | None
    pa: Array | None


class Observation(NamedTuple):
    """The admitted agents of one cycle, one entry each, and what their tracks add."""

    x: Array  # [m]
    y: Array  # [m]
    raw_yaw: Array  # [rad] as received (what the track keeps)
    yaw: Array  # [rad] wrapped
    v: Array  # [m/s]
    dt: Array  # [s] since the track's previous observation, 0 for a new track
    seen: NDArray[np.bool_]  # the track was observed before
    safe_dt: Array  # [s] dt, 1 for a new track (a divisor)
    a_obs: Array  # [m/s^2] speed change over dt, 0 for a new track


class Tracks:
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

    def observe(self, slots: NDArray[np.int64], cols: Array, now: float) -> Observation:
        """The agents' (x, y, yaw, v) rows ``cols`` at ``now``, their tracks in ``slots``."""
        x, y, raw_yaw, v = np.ascontiguousarray(cols.T)
        yaw = wrap_angle(raw_yaw)  # any finite yaw is legal on the wire; differences must stay finite
        dt = now - self.stamp[slots]
        seen = dt > 1e-6  # dt = 0 marks a new track
        safe_dt = np.where(seen, dt, 1.0)
        a_obs = np.where(seen, (v - self.v[slots]) / safe_dt, 0.0)
        return Observation(x, y, raw_yaw, yaw, v, dt, seen, safe_dt, a_obs)

    def yaw_rates(
        self, obs: Observation, slots: NDArray[np.int64], rows: NDArray[np.int64], limit: float
    ) -> Array:
        """[rad/s] Turn rate of the agents ``rows`` since their tracks' last observation,
        within +-``limit`` (0 for a new track)."""
        turn = wrap_angle(obs.yaw[rows] - self.yaw[slots[rows]]) / obs.safe_dt[rows]
        return clip(np.where(obs.seen[rows], turn, 0.0), -limit, limit)

    def update(
        self, slots: NDArray[np.int64], obs: Observation, now: float, keyset: NDArray[np.int64]
    ) -> None:
        """The cycle's observation becomes the tracks' last; ``keyset``: their particles'
        (-1: none)."""
        self.stamp[slots], self.v[slots], self.yaw[slots] = now, obs.v, obs.raw_yaw
        self.keyset[slots] = keyset


class TrackView(Mapping[int, TrackState]):
    """Read-only view of the predictor's tracks by track id."""

    def __init__(self, tracks: Tracks) -> None:
        self._tracks = tracks

    def __getitem__(self, track_id: int) -> TrackState:
        return self._tracks.state(track_id)

    def __iter__(self) -> Iterator[int]:
        return iter(self._tracks.slot)

    def __len__(self) -> int:
        return len(self._tracks.slot)
