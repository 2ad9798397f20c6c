"""What the pipeline sees of a recording's other vehicles: their recorded states as an
ObjectList, as they are (``--noise none``) or through one of the closed loop's noise
profiles (giveway.sim.noise: field of view, missed detections, Gaussian errors, turn
signals not read, ghost objects, latency), drawn from a generator seeded per run.

Recorded vehicles keep their track ids; ghosts get ids from ``GHOST_IDS`` on.
"""

import random

from giveway.schemas.v1 import ObjectList, TrackedObject
from giveway.sim.noise import NoisyView, Truth
from giveway.sim.params import NoiseProfile

GHOST_IDS = 1_000_000  # the first ghost's track id: above every recording's


class RecordedPerception:
    """One run's view of the others: ``observe`` takes a frame's recorded objects and gives
    the ObjectList due now (None while the profile's latency has not passed yet)."""

    def __init__(self, noise: NoiseProfile, *, fov: float, seed: int, step: float) -> None:
        self.view = NoisyView(noise, fov, random.Random(seed), step)
        self._ghost_ids: dict[str, int] = {}

    def track_id(self, vid: str) -> int:
        if vid.isdigit():
            return int(vid)
        if vid not in self._ghost_ids:
            self._ghost_ids[vid] = GHOST_IDS + len(self._ghost_ids)
        return self._ghost_ids[vid]

    def observe(self, stamp: float, objects: list[TrackedObject], ego_xy: tuple[float, float]) -> ObjectList | None:
        truth = [
            Truth(
                vid=str(o.track_id), x=o.x, y=o.y, yaw=o.yaw, v=o.v, length=o.length, width=o.width,
                height=o.height, object_class=o.object_class, turn_signal=o.turn_signal,
            )
            for o in objects
        ]
        return self.view.observe(stamp, truth, ego_xy, self.track_id)


def run_seed(seed: int, track_id: int) -> int:
    """The generator seed of the run of ego track ``track_id`` with ``--seed seed``."""
    return seed * 1_000_003 + track_id
