"""A lane sequence as one path: its centreline points, the lane of each, and the EgoRoute
message the decider takes.

Pure: numpy and stdlib.
"""

import numpy as np

from giveway.geometry import arc_lengths, headings
from giveway.schemas.v1 import EgoRoute, MapLanes


def lane_path(lanes: MapLanes, lane_ids: list[str]) -> tuple[np.ndarray, list[str]]:
    """The centreline ((n, 2) [m]) through ``lane_ids`` in order and the lane of each point;
    a point two lanes share is kept once, on the earlier lane."""
    by_id = {ln.id: ln for ln in lanes.lanes}
    pts: list[tuple[float, float]] = []
    ids: list[str] = []
    for lid in lane_ids:
        for x, y, _ in by_id[lid].waypoints:
            if pts and abs(pts[-1][0] - x) < 1e-6 and abs(pts[-1][1] - y) < 1e-6:
                continue
            pts.append((float(x), float(y)))
            ids.append(lid)
    return np.asarray(pts, dtype=float), ids


def route_message(lanes: MapLanes, lane_ids: list[str], stamp: float) -> EgoRoute:
    """The EgoRoute along ``lane_ids``, each waypoint carrying its lane."""
    pts, ids = lane_path(lanes, lane_ids)
    yaw, s = headings(pts), arc_lengths(pts)
    return EgoRoute(
        stamp=stamp,
        waypoints=[(float(x), float(y), float(a)) for (x, y), a in zip(pts, yaw, strict=True)],
        lane_ids=ids,
        arc_length=[float(v) for v in s],
    )
