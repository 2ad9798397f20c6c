"""Native YAML maps: small hand-written maps for tests and docs (format in README.md)."""

from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from giveway.geometry import point_at
from giveway.services.map.model import (
    LaneData,
    MapLoadError,
    MapModel,
    StopLineData,
    lane_waypoints,
    pose_on_lane,
)
from giveway.services.map.params import MapParams

Point = tuple[float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class YamlLane(_Strict):
    id: Annotated[str, Field(min_length=1, max_length=128)]
    centerline: Annotated[list[Point], Field(min_length=2, description="[[x, y], ...] in metres")]
    successors: list[str] = []
    left: str | None = None
    right: str | None = None
    speed_limit: float | None = Field(default=None, gt=0.0, le=100.0, description="[m/s]")
    width: float | None = Field(default=None, gt=0.0, le=20.0, description="[m]")
    is_junction: bool = False


class YamlStopLine(_Strict):
    lane: str
    kind: Literal["yield", "stop", "traffic_light", "all_way_stop"]
    id: str | None = None
    source: str | None = None
    at: float | None = Field(default=None, ge=0.0, description="[m] along the lane; default its end")
    right_of_way_lanes: list[str] | None = None
    yield_links: list[str] | None = Field(
        default=None, description="successors of the lane whose link gives way here; default every link"
    )
    right_of_way_by_link: dict[str, list[str]] | None = Field(
        default=None, description="per successor of the lane, the lanes with priority over that link"
    )


class YamlMap(_Strict):
    map_id: str = "yaml_map"
    lanes: Annotated[list[YamlLane], Field(min_length=1)]
    stop_lines: list[YamlStopLine] = []


def load_yaml(path: Path, params: MapParams) -> MapModel:
    if not path.is_file():
        raise MapLoadError(f"map file {path} does not exist")
    try:
        doc = YamlMap.model_validate(yaml.safe_load(path.read_text()) or {})
    except yaml.YAMLError as exc:
        raise MapLoadError(f"{path} is not valid YAML: {' '.join(str(exc).split())}") from None
    except ValidationError as exc:
        problems = "; ".join(f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors())
        raise MapLoadError(f"{path}: {problems}") from None
    return build_yaml_map(doc, params)


def build_yaml_map(doc: YamlMap, params: MapParams) -> MapModel:
    ids = [lane.id for lane in doc.lanes]
    if len(set(ids)) != len(ids):
        raise MapLoadError(f"lane ids repeat: {sorted({i for i in ids if ids.count(i) > 1})}")
    known = set(ids)
    warnings = []
    predecessors: dict[str, list[str]] = {i: [] for i in ids}
    for lane in doc.lanes:
        for ref in [*lane.successors, lane.left, lane.right]:
            if ref is not None and ref not in known:
                warnings.append(f"lane {lane.id} refers to unknown lane {ref}; reference dropped")
        for s in lane.successors:
            if s in known:
                predecessors[s].append(lane.id)
    lanes = {}
    for lane in doc.lanes:
        try:
            waypoints, coarse = lane_waypoints(np.array(lane.centerline), params.waypoint_spacing)
        except MapLoadError as exc:
            raise MapLoadError(f"lane {lane.id}: {exc}") from None
        if coarse:
            warnings.append(f"lane {lane.id}: {coarse}")
        lanes[lane.id] = LaneData(
            id=lane.id,
            waypoints=waypoints,
            successors=tuple(s for s in lane.successors if s in known),
            predecessors=tuple(predecessors[lane.id]),
            left=lane.left if lane.left in known else None,
            right=lane.right if lane.right in known else None,
            speed_limit=lane.speed_limit or params.default_speed_limit,
            width=lane.width or params.default_lane_width,
            is_junction=lane.is_junction,
        )
    stops = []
    for line in doc.stop_lines:
        if line.lane not in lanes:
            raise MapLoadError(f"stop line on unknown lane {line.lane!r}")
        wp = lanes[line.lane].waypoints
        point = None
        if line.at is not None:
            point = point_at(wp, line.at)[0, :2]
        pose, _ = pose_on_lane(wp, point)
        sid = line.id or f"stop:{line.lane}"
        links, by_link = _links(line, sid, lanes[line.lane], known, warnings)
        stops.append(
            StopLineData(
                id=sid,
                lane=line.lane,
                pose=pose,
                kind=line.kind,
                source=line.source or sid,
                right_of_way_lanes=None if line.right_of_way_lanes is None else tuple(line.right_of_way_lanes),
                yield_links=links,
                right_of_way_by_link=by_link,
            )
        )
    if len({s.id for s in stops}) != len(stops):
        raise MapLoadError("stop line ids repeat (give each an id)")
    return MapModel(map_id=doc.map_id[:128], lanes=lanes, stop_lines=stops, warnings=warnings, source_format="yaml")


def _links(
    line: YamlStopLine, sid: str, lane: LaneData, known: set[str], warnings: list[str]
) -> tuple[tuple[str, ...] | None, tuple[tuple[str, tuple[str, ...]], ...] | None]:
    """A line's ``yield_links`` and ``right_of_way_by_link`` as the model keeps them. A link
    names a successor of the line's lane (anything else is an error: the line would bind, or
    give priority over, a link that does not leave it); a priority lane the map lacks is
    dropped with a warning."""
    named_links = {"yield_links": line.yield_links or [], "right_of_way_by_link": line.right_of_way_by_link or {}}
    for name, named in named_links.items():
        stray = sorted(set(named) - set(lane.successors))
        if stray:
            raise MapLoadError(f"stop line {sid}: {name} names {stray}, not successors of lane {lane.id}")
    links = None if line.yield_links is None else tuple(line.yield_links)
    if line.right_of_way_by_link is None:
        return links, None
    by_link = []
    for link, priority in sorted(line.right_of_way_by_link.items()):
        for ref in priority:
            if ref not in known:
                warnings.append(f"stop line {sid} refers to unknown lane {ref}; reference dropped")
        by_link.append((link, tuple(ref for ref in priority if ref in known)))
    return links, tuple(by_link)
