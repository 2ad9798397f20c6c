"""A synthetic give-way scene of any size, for benchmarks (pure: no Zenoh, no clock).

``lanes`` parallel priority lanes run east along y = 0, 3.5, 7, ... for ``length``
metres; ego comes north on its own lane and must give way at a stop line just
south of them. ``n_agents`` cars are spread evenly over the priority lanes and
drive at their own constant speeds, wrapping around at the end of the road.
"""

from dataclasses import dataclass

import numpy as np

from giveway.geometry import arc_lengths, resample
from giveway.schemas import v1

LANE_SPACING = 3.5
EGO_X = 500.0


@dataclass
class SyntheticScene:
    n_agents: int
    seed: int = 0
    length: float = 1000.0

    def __post_init__(self) -> None:
        rng = np.random.default_rng(self.seed)
        self.n_lanes = max(2, int(np.ceil(self.n_agents * 12.0 / self.length)))
        self.lane_of = np.arange(self.n_agents) % self.n_lanes
        self.s0 = rng.uniform(0.0, self.length, self.n_agents)
        self.speed = rng.uniform(8.0, 14.0, self.n_agents)

    def map_messages(self) -> tuple[v1.MapLanes, v1.StopLines]:
        lanes = []
        for i in range(self.n_lanes):
            y = i * LANE_SPACING
            pts = resample(np.array([[0.0, y], [self.length, y]]), 1.0)
            lanes.append(v1.Lane(id=f"main_{i}", waypoints=[tuple(map(float, p)) for p in pts],
                                 speed_limit=13.9, width=3.5))
        approach = resample(np.array([[EGO_X, -150.0], [EGO_X, -6.0]]), 1.0)
        crossing = resample(np.array([[EGO_X, -6.0], [EGO_X, self.n_lanes * LANE_SPACING + 50.0]]), 1.0)
        lanes.append(v1.Lane(id="ego_in", waypoints=[tuple(map(float, p)) for p in approach],
                             successors=["ego_cross"], speed_limit=13.9, width=3.5))
        lanes.append(v1.Lane(id="ego_cross", waypoints=[tuple(map(float, p)) for p in crossing],
                             predecessors=["ego_in"], speed_limit=13.9, width=3.5, is_junction=True))
        stop = v1.StopLine(id="stop:ego_in", lane="ego_in", pose=v1.Pose(x=EGO_X, y=-6.0, yaw=np.pi / 2),
                           kind="yield", source="synthetic")
        map_hash = f"synthetic-{self.n_agents}-{self.seed}"
        return (v1.MapLanes(map_id="synthetic", content_hash=map_hash, lanes=lanes),
                v1.StopLines(map_id="synthetic", content_hash=map_hash, stop_lines=[stop]))

    def route(self, stamp: float) -> v1.EgoRoute:
        pts = resample(np.array([[EGO_X, -150.0], [EGO_X, -6.0], [EGO_X, self.n_lanes * LANE_SPACING + 50.0]]), 1.0)
        s = arc_lengths(pts)
        lane_ids = ["ego_in" if y <= -6.0 else "ego_cross" for y in pts[:, 1]]
        return v1.EgoRoute(stamp=stamp, waypoints=[tuple(map(float, p)) for p in pts], lane_ids=lane_ids,
                           arc_length=[float(v) for v in s])

    def ego(self, stamp: float) -> v1.EgoState:
        # Ego creeps toward the line and starts again from the south every 15 s.
        y = -80.0 + (stamp % 15.0) * 5.0
        return v1.EgoState(stamp=stamp, pose=v1.Pose(x=EGO_X, y=min(y, -7.0), yaw=np.pi / 2), speed=5.0,
                           dimensions=v1.Dimensions(length=4.8, width=1.9, height=1.6))

    def objects(self, stamp: float) -> v1.ObjectList:
        s = (self.s0 + self.speed * stamp) % self.length
        y = self.lane_of * LANE_SPACING
        objs = [
            v1.TrackedObject(track_id=i, x=float(s[i]), y=float(y[i]), yaw=0.0, v=float(self.speed[i]),
                             width=1.8, length=4.5)
            for i in range(self.n_agents)
        ]
        return v1.ObjectList(stamp=stamp, objects=objs)
