"""The map model every loader produces: lanes as waypoint sequences and stop lines (M = L ∪ S).

Pure: numpy and stdlib only. A subscriber rebuilds the same model from MapLanes and
StopLines (``MapModel.from_messages``) and checks it with ``content_hash``.
"""

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from giveway.geometry import Array, arc_lengths, headings, project, resample
from giveway.schemas.v1 import Lane, MapLanes, Pose, StopLine, StopLines
from giveway.schemas.v1.common import MAX_WAYPOINTS_PER_LANE

STOP_LINE_KINDS = ("yield", "stop", "traffic_light", "all_way_stop")


class MapLoadError(Exception):
    """The map cannot be used at all (the message is one line for the user)."""


@dataclass(frozen=True)
class LaneData:
    id: str
    waypoints: Array  # (N, 3) x [m], y [m], yaw [rad]
    successors: tuple[str, ...] = ()
    predecessors: tuple[str, ...] = ()
    left: str | None = None
    right: str | None = None
    speed_limit: float = 13.89  # [m/s]
    width: float = 3.5  # [m]
    is_junction: bool = False

    @property
    def arc_length(self) -> Array:
        return arc_lengths(self.waypoints[:, :2])

    @property
    def length(self) -> float:
        return float(self.arc_length[-1])


@dataclass(frozen=True)
class StopLineData:
    id: str
    lane: str
    pose: tuple[float, float, float]  # x [m], y [m], yaw [rad]
    kind: str
    source: str
    right_of_way_lanes: tuple[str, ...] | None = None
    yield_links: tuple[str, ...] | None = None  # successors that give way here; None: all
    # (successor, its priority lanes) per link leaving the lane; None: right_of_way_lanes for all
    right_of_way_by_link: tuple[tuple[str, tuple[str, ...]], ...] | None = None


@dataclass
class MapModel:
    map_id: str
    lanes: dict[str, LaneData]
    stop_lines: list[StopLineData]
    warnings: list[str] = field(default_factory=list)
    source_format: str = "yaml"
    # The source format's own router ``(from, to, lane_changes) -> lane ids | None``, where it
    # has one (Lanelet2's RoutingGraph); not part of the content, so a rebuilt map lacks it.
    router: Callable[[str, str, bool], list[str] | None] | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.lanes = dict(sorted(self.lanes.items()))
        self.stop_lines = sorted(self.stop_lines, key=lambda s: s.id)
        if not self.lanes:
            raise MapLoadError(f"map {self.map_id!r} has no drivable lanes")

    # -- wire form ---------------------------------------------------------------
    def to_messages(self) -> tuple[MapLanes, StopLines]:
        lanes = [_lane_message(lane) for lane in self.lanes.values()]
        stops = [_stop_message(s) for s in self.stop_lines]
        digest = content_hash(lanes, stops)
        return (
            MapLanes(map_id=self.map_id, content_hash=digest, lanes=lanes),
            StopLines(map_id=self.map_id, content_hash=digest, stop_lines=stops),
        )

    @property
    def content_hash(self) -> str:
        return self.to_messages()[0].content_hash

    @classmethod
    def from_messages(cls, lanes: MapLanes, stop_lines: StopLines) -> "MapModel":
        if lanes.content_hash != stop_lines.content_hash:
            raise MapLoadError("MapLanes and StopLines come from different maps (content hashes differ)")
        model = cls(
            map_id=lanes.map_id,
            lanes={
                m.id: LaneData(
                    id=m.id,
                    waypoints=np.asarray(m.waypoints, dtype=float),
                    successors=tuple(m.successors),
                    predecessors=tuple(m.predecessors),
                    left=m.left,
                    right=m.right,
                    speed_limit=m.speed_limit,
                    width=m.width,
                    is_junction=m.is_junction,
                )
                for m in lanes.lanes
            },
            stop_lines=[
                StopLineData(
                    id=s.id,
                    lane=s.lane,
                    pose=(s.pose.x, s.pose.y, s.pose.yaw),
                    kind=s.kind,
                    source=s.source,
                    right_of_way_lanes=None if s.right_of_way_lanes is None else tuple(s.right_of_way_lanes),
                    yield_links=None if s.yield_links is None else tuple(s.yield_links),
                    right_of_way_by_link=None
                    if s.right_of_way_by_link is None
                    else tuple((k, tuple(v)) for k, v in s.right_of_way_by_link.items()),
                )
                for s in stop_lines.stop_lines
            ],
            source_format="messages",
        )
        if model.content_hash != lanes.content_hash:
            raise MapLoadError("rebuilt map does not match its content hash")
        return model

    # -- summaries -----------------------------------------------------------------
    def counts(self) -> dict[str, int]:
        out = dict.fromkeys(STOP_LINE_KINDS, 0)
        for s in self.stop_lines:
            out[s.kind] += 1
        return out

    def summary(self) -> dict:
        """The ``giveway map inspect --json`` document."""
        return {
            "map_id": self.map_id,
            "format": self.source_format,
            "lanes": len(self.lanes),
            "junction_lanes": sum(lane.is_junction for lane in self.lanes.values()),
            "stop_lines": self.counts(),
            "yield_stop_lines": [
                {"id": s.id, "lane": s.lane, "source": s.source} for s in self.stop_lines if s.kind == "yield"
            ],
            "warnings": list(self.warnings),
            "content_hash": self.content_hash,
        }


def content_hash(lanes: list[Lane], stop_lines: list[StopLine]) -> str:
    """sha256 hex of the canonical JSON of lanes and stop lines (sorted by id, floats as repr)."""
    doc = {
        "lanes": sorted((m.model_dump(mode="json") for m in lanes), key=lambda d: d["id"]),
        "stop_lines": sorted((m.model_dump(mode="json") for m in stop_lines), key=lambda d: d["id"]),
    }
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def lane_waypoints(centerline: Array, spacing: float) -> tuple[Array, str | None]:
    """``(N, 3)`` waypoints at most ``spacing`` apart that keep every vertex of the centerline.

    Keeping the vertices keeps the lane's length exactly the centerline's length, so route
    costs agree with lanelet2's (which measures the centerline itself). A lane too long for
    the wire limit gets coarser points and a warning.
    """
    pts = np.asarray(centerline, dtype=float)[:, :2]
    keep = np.concatenate(([True], np.hypot(*np.diff(pts, axis=0).T) > 1e-6)) if len(pts) > 1 else [True]
    pts = pts[keep]
    if len(pts) < 2:
        raise MapLoadError("a lane centerline needs at least two distinct points")
    seg = np.hypot(*np.diff(pts, axis=0).T)
    warning = None
    pieces = np.maximum(np.ceil(seg / spacing - 1e-9), 1).astype(int)
    if pieces.sum() + 1 > MAX_WAYPOINTS_PER_LANE:
        warning = f"lane is {seg.sum():.0f} m long: waypoints coarser than {spacing} m to fit the wire limit"
        return resample(pts, seg.sum() / (MAX_WAYPOINTS_PER_LANE - 2)), warning
    parts = [pts[i] + np.outer(np.arange(n) / n, pts[i + 1] - pts[i]) for i, n in enumerate(pieces)]
    xy = np.vstack([*parts, pts[-1:]])
    return np.column_stack((xy, headings(xy))), warning


def pose_on_lane(centerline: Array, point: Array | None) -> tuple[tuple[float, float, float], float]:
    """Foot point of ``point`` on the centerline (its end when None) and the distance to it [m]."""
    line = np.asarray(centerline, dtype=float)[:, :2]
    if point is None:
        d = line[-1] - line[-2]
        return (float(line[-1, 0]), float(line[-1, 1]), float(np.arctan2(d[1], d[0]))), 0.0
    proj = project(np.asarray(point, dtype=float)[None, :2], line)
    seg = int(proj.segment[0])
    a, b = line[seg], line[seg + 1]
    t = float(np.clip(np.dot(point[:2] - a, b - a) / max(float(np.dot(b - a, b - a)), 1e-12), 0.0, 1.0))
    foot = a + t * (b - a)
    return (float(foot[0]), float(foot[1]), float(proj.heading[0])), float(proj.distance[0])


def _lane_message(lane: LaneData) -> Lane:
    return Lane(
        id=lane.id,
        waypoints=[(float(x), float(y), float(yaw)) for x, y, yaw in lane.waypoints],
        successors=list(lane.successors),
        predecessors=list(lane.predecessors),
        left=lane.left,
        right=lane.right,
        speed_limit=lane.speed_limit,
        width=lane.width,
        is_junction=lane.is_junction,
    )


def _stop_message(s: StopLineData) -> StopLine:
    return StopLine(
        id=s.id,
        lane=s.lane,
        pose=Pose(x=s.pose[0], y=s.pose[1], yaw=s.pose[2]),
        kind=s.kind,  # type: ignore[arg-type]
        source=s.source,
        right_of_way_lanes=None if s.right_of_way_lanes is None else list(s.right_of_way_lanes),
        yield_links=None if s.yield_links is None else list(s.yield_links),
        right_of_way_by_link=None
        if s.right_of_way_by_link is None
        else {k: list(v) for k, v in s.right_of_way_by_link},
    )
