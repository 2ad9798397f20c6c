"""Perception as the bridge plays it: SUMO's ground truth of the other vehicles as an
ObjectList, centred from front bumpers, through the noise profile (giveway.sim.noise: field
of view, seeded misses, errors and ghosts), delivered after its latency."""

import random

import libsumo as traci

from giveway.schemas.v1 import ObjectList
from giveway.sim.noise import NoisyView, Truth
from giveway.sim.params import NoiseProfile
from giveway.sim.sumo_io import center_pose, turn_signal

# SUMO's vehicle classes as the object classes of an ObjectList
CLASSES = {
    "passenger": "car",
    "delivery": "truck",
    "truck": "truck",
    "trailer": "truck",
    "bus": "bus",
    "coach": "bus",
    "motorcycle": "motorcycle",
    "moped": "motorcycle",
    "bicycle": "bicycle",
    "pedestrian": "pedestrian",
}


class Perception:
    """SUMO's ground truth as an ObjectList: centres from front bumpers, seeded noise, latency."""

    def __init__(self, noise: NoiseProfile, fov: float, rng: random.Random, step: float) -> None:
        self.view = NoisyView(noise, fov, rng, step)
        self.ids: dict[str, int] = {}  # SUMO vehicle id (or ghost-<n>) -> track id
        self._types: dict[str, tuple[float, float, float, str]] = {}

    def track_id(self, vid: str) -> int:
        if vid not in self.ids:
            self.ids[vid] = len(self.ids) + 1
        return self.ids[vid]

    def vtype(self, type_id: str) -> tuple[float, float, float, str]:
        if type_id not in self._types:
            vt = traci.vehicletype
            self._types[type_id] = (
                vt.getLength(type_id),
                vt.getWidth(type_id),
                vt.getHeight(type_id),
                CLASSES.get(vt.getVehicleClass(type_id), "unknown"),
            )
        return self._types[type_id]

    def truth(self, ego: str) -> list[Truth]:
        """Every vehicle but ego as SUMO has it, centred, in SUMO's order."""
        out = []
        for vid in traci.vehicle.getIDList():
            if vid == ego:
                continue
            length, width, height, cls = self.vtype(traci.vehicle.getTypeID(vid))
            x, y, yaw = center_pose(traci.vehicle.getPosition(vid), traci.vehicle.getAngle(vid), length)
            out.append(
                Truth(
                    vid=vid, x=x, y=y, yaw=yaw, v=traci.vehicle.getSpeed(vid),
                    length=length, width=width, height=height, object_class=cls,
                    turn_signal=turn_signal(traci.vehicle.getSignals(vid)),
                )
            )
        return out

    def observe(self, stamp: float, ego: str, ego_xy: tuple[float, float]) -> ObjectList | None:
        """This step's frame goes in; the frame due after the latency comes out (None before)."""
        return self.view.observe(stamp, self.truth(ego), ego_xy, self.track_id)
