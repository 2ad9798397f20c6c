"""SUMO .net.xml -> MapModel through sumolib, in the network's own x/y coordinates.

Convention shared with the SUMO bridge: lane ids are SUMO lane ids (internal ones
like ``:J1_0_0`` included, marked ``is_junction``), shapes exactly as
``lane.getShape()`` gives them, and successors follow the connections through their
internal (via) lanes, so a route through a junction reads incoming -> internal -> outgoing.
"""

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from giveway.services.map.model import (
    LaneData,
    MapLoadError,
    MapModel,
    StopLineData,
    lane_waypoints,
    pose_on_lane,
)
from giveway.services.map.params import MapParams

# SUMO link states that must give way, and what kind of line they make. Major ("M"),
# right-before-left ("=") and unregulated ("O") links make none; a link a traffic light
# controls makes a traffic_light line. Where one lane has links of several kinds the
# first in KIND_ORDER wins: the strictest rule a driver on that lane may face.
MINOR_STATES = {"s": "stop", "w": "all_way_stop", "m": "yield"}
KIND_ORDER = ("traffic_light", "stop", "all_way_stop", "yield")


@dataclass
class _Links:
    """What the lanes' outgoing connections say, per lane id."""

    shapes: dict[str, np.ndarray] = field(default_factory=dict)
    successors: dict[str, list[str]] = field(default_factory=dict)
    predecessors: dict[str, list[str]] = field(default_factory=dict)
    link_kinds: dict[str, set[str]] = field(default_factory=dict)
    # A main-road lane may give way on one link only (its left turn): the line names those links.
    minor_links: dict[str, list[str]] = field(default_factory=dict)
    # Per minor link (keyed by its successor, the via lane), the incoming lanes whose links the
    # junction lets go before it.
    link_priority: dict[str, dict[str, set[str]]] = field(default_factory=dict)


def load_sumo(path: Path, params: MapParams) -> MapModel:
    net = _read_net(path)
    warnings: list[str] = []
    links = _read_links(net, warnings)
    if not links.shapes:
        raise MapLoadError(f"{path}: no lane a passenger car may use")
    _link_predecessors(links)
    lanes = _lanes(net, links, params=params, warnings=warnings)
    stops = _stop_lines(links)
    junctions = [n for n in net.getNodes() if n.getType() not in ("dead_end",) and n.getIncoming() and n.getOutgoing()]
    if not junctions:
        warnings.append(f"{path.name}: network has no junctions: no stop lines, routes never leave their edge")
    elif not stops:
        warnings.append(f"{path.name}: no link gives way anywhere (all major, right-before-left or unregulated)")
    map_id = path.name.removesuffix(".xml").removesuffix(".net")[:128] or "map"
    return MapModel(map_id=map_id, lanes=lanes, stop_lines=stops, warnings=warnings, source_format="sumo")


def _read_net(path: Path):
    """The network as sumolib reads it, internal lanes included; MapLoadError if it cannot."""
    import sumolib

    if not path.is_file():
        raise MapLoadError(f"map file {path} does not exist")
    try:
        ET.parse(path)
    except ET.ParseError as exc:
        raise MapLoadError(f"{path} is not valid XML: {exc}") from None
    try:
        return sumolib.net.readNet(str(path), withInternal=True)
    except Exception as exc:  # sumolib raises whatever its parser meets
        raise MapLoadError(f"{path}: sumolib cannot read it: {type(exc).__name__}: {exc}") from None


def _read_links(net, warnings: list[str]) -> _Links:
    """Shapes of the lanes a passenger car may use, their successors (through via lanes)
    and, per incoming lane, the kinds of its links that give way."""
    links = _Links()
    for edge in net.getEdges(withInternal=True):
        if edge.getFunction() in ("walkingarea", "crossing"):
            continue
        edge_lanes = [lane for lane in edge.getLanes() if lane.allows("passenger")]
        for lane in edge_lanes:
            lane_id = lane.getID()
            shape = np.asarray(lane.getShape(), dtype=float)[:, :2]
            if len(shape) < 2 or float(np.sum(np.hypot(*np.diff(shape, axis=0).T))) < 1e-3:
                warnings.append(f"lane {lane_id}: shape shorter than 1 mm; lane dropped")
                continue
            links.shapes[lane_id] = shape
            succ: list[str] = []
            kinds: set[str] = set()
            minor: list[str] = []
            for conn in lane.getOutgoing():
                via = conn.getViaLaneID()
                target = via or conn.getToLane().getID()
                if target not in succ:
                    succ.append(target)
                if conn.getTLSID():
                    kinds.add("traffic_light")
                    minor.append(target)
                elif conn.getState() in MINOR_STATES:
                    kinds.add(MINOR_STATES[conn.getState()])
                    minor.append(target)
                    by_link = links.link_priority.setdefault(lane_id, {})
                    by_link.setdefault(target, set()).update(_prohibitor_lanes(conn))
            links.successors[lane_id] = succ
            if kinds and edge.getFunction() != "internal":
                links.link_kinds[lane_id] = kinds
                links.minor_links[lane_id] = minor
    return links


def _link_predecessors(links: _Links) -> None:
    """Successors narrowed to the kept lanes, and the predecessors they imply."""
    links.predecessors = {k: [] for k in links.shapes}
    for lane_id, succ in links.successors.items():
        links.successors[lane_id] = [s for s in succ if s in links.shapes]
        for s in links.successors[lane_id]:
            links.predecessors[s].append(lane_id)


def _lanes(net, links: _Links, *, params: MapParams, warnings: list[str]) -> dict[str, LaneData]:
    lanes: dict[str, LaneData] = {}
    shapes = links.shapes
    for edge in net.getEdges(withInternal=True):
        ids = [lane.getID() for lane in edge.getLanes() if lane.getID() in shapes]
        internal = edge.getFunction() == "internal"
        for lane in edge.getLanes():
            lane_id = lane.getID()
            if lane_id not in shapes:
                continue
            waypoints, coarse = lane_waypoints(shapes[lane_id], params.waypoint_spacing)
            if coarse:
                warnings.append(f"lane {lane_id}: {coarse}")
            # SUMO numbers lanes from the right: index + 1 is the neighbour on the left.
            idx = lane.getIndex()
            left = f"{edge.getID()}_{idx + 1}" if not internal else None
            right = f"{edge.getID()}_{idx - 1}" if not internal and idx > 0 else None
            speed = float(lane.getSpeed())
            width = float(lane.getWidth())
            lanes[lane_id] = LaneData(
                id=lane_id,
                waypoints=waypoints,
                successors=tuple(links.successors[lane_id]),
                predecessors=tuple(links.predecessors[lane_id]),
                left=left if left in ids else None,
                right=right if right in ids else None,
                speed_limit=min(speed, 100.0) if speed > 0 else params.default_speed_limit,
                width=min(width, 20.0) if width > 0 else params.default_lane_width,
                is_junction=internal,
            )
    return lanes


def _stop_lines(links: _Links) -> list[StopLineData]:
    """One line at the end of every incoming lane with a link that gives way."""
    stops = []
    shapes = links.shapes
    for lane_id, kinds in links.link_kinds.items():
        kind = next(k for k in KIND_ORDER if k in kinds)
        pose, _ = pose_on_lane(shapes[lane_id], None)
        yield_links = tuple(s for s in links.minor_links[lane_id] if s in shapes)
        priority = set().union(*links.link_priority.get(lane_id, {}).values())
        stops.append(
            StopLineData(
                id=f"stop:{lane_id}",
                lane=lane_id,
                pose=pose,
                kind=kind,
                source=lane_id,
                yield_links=None if set(yield_links) == set(links.successors[lane_id]) else yield_links,
                # a traffic light's line has no fixed priority; a line whose junction names no
                # prohibitor is left unknown rather than "gives way to nobody"
                right_of_way_lanes=tuple(sorted(priority & shapes.keys()))
                if kind != "traffic_light" and priority
                else None,
                right_of_way_by_link=_by_link(links, lane_id) if kind != "traffic_light" and priority else None,
            )
        )
    return stops


def _by_link(links: _Links, lane_id: str) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """Per link of ``lane_id`` that gives way (its successor lane), the lanes going first:
    a minor road's straight link gives way to the main road only, its left turn to the
    oncoming minor road's straight link too."""
    shapes = links.shapes
    return tuple(
        (target, tuple(sorted(lanes & shapes.keys())))
        for target, lanes in sorted(links.link_priority.get(lane_id, {}).items())
        if target in shapes
    )


def _prohibitor_lanes(conn) -> set[str]:
    """The incoming lanes of the links that the junction lets go before ``conn`` (its
    ``<request response>`` bits, through sumolib's ``Node.forbids``)."""
    node = conn.getFrom().getToNode()
    return {
        other.getFromLane().getID()
        for other in node.getConnections()
        if other is not conn and node.forbids(other, conn)
    }
