"""Perception as the bridge plays it: SUMO's ground truth of the other vehicles as an
ObjectList, centred from front bumpers, within the field of view, with the noise profile's
seeded misses and errors, delivered after its latency."""

import math
import random
from collections import deque

import libsumo as traci

from giveway.schemas.v1 import ObjectList, TrackedObject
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
        self.noise = noise
        self.fov = noise.range or fov
        self.rng = rng
        self.delay_steps = round(noise.latency / step)
        self.ids: dict[str, int] = {}
        self.queue: deque[ObjectList] = deque()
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

    def observe(self, stamp: float, ego: str, ego_xy: tuple[float, float]) -> ObjectList | None:
        n = self.noise
        objs = []
        for vid in traci.vehicle.getIDList():
            if vid == ego:
                continue
            length, width, height, cls = self.vtype(traci.vehicle.getTypeID(vid))
            x, y, yaw = center_pose(
                traci.vehicle.getPosition(vid), traci.vehicle.getAngle(vid), length
            )
            if math.hypot(x - ego_xy[0], y - ego_xy[1]) > self.fov:
                continue
            tid = self.track_id(vid)
            if n.miss_probability and self.rng.random() < n.miss_probability:
                continue
            v = traci.vehicle.getSpeed(vid)
            if n.position_sigma:
                x += self.rng.gauss(0.0, n.position_sigma)
                y += self.rng.gauss(0.0, n.position_sigma)
            if n.heading_sigma:
                yaw += self.rng.gauss(0.0, n.heading_sigma)
            if n.speed_sigma:
                v = max(0.0, v + self.rng.gauss(0.0, n.speed_sigma))
            signal = None
            if not (n.signal_miss_probability and self.rng.random() < n.signal_miss_probability):
                signal = turn_signal(traci.vehicle.getSignals(vid))
            objs.append(
                TrackedObject(
                    track_id=tid,
                    x=x,
                    y=y,
                    yaw=math.remainder(yaw, math.tau),
                    v=min(v, 99.0),
                    width=min(width, 5.0),
                    length=min(length, 30.0),
                    height=min(height, 6.0),
                    object_class=cls,
                    turn_signal=signal,
                )
            )
        self.queue.append(ObjectList(stamp=stamp, objects=objs))
        if len(self.queue) > self.delay_steps:
            return self.queue.popleft()
        return None
