"""SUMO .net.xml -> MapModel through sumolib, in the network's own x/y coordinates.

Convention shared with the SUMO bridge: lane ids are SUMO lane ids (internal ones
like ``:J1_0_0`` included, marked ``is_junction``), shapes exactly as
``lane.getShape()`` gives them, and successors follow the connections through their
internal (via) lanes, so a route through a junction reads incoming -> internal -> outgoing.
"""

import xml.etree.ElementTree as ET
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


def load_sumo(path: Path, params: MapParams) -> MapModel:
    import sumolib

    if not path.is_file():
        raise MapLoadError(f"map file {path} does not exist")
    try:
        ET.parse(path)
    except ET.ParseError as exc:
        raise MapLoadError(f"{path} is not valid XML: {exc}") from None
    try:
        net = sumolib.net.readNet(str(path), withInternal=True)
    except Exception as exc:  # sumolib raises whatever its parser meets
        raise MapLoadError(f"{path}: sumolib cannot read it: {type(exc).__name__}: {exc}") from None

    warnings: list[str] = []
    lanes: dict[str, LaneData] = {}
    shapes: dict[str, np.ndarray] = {}
    successors: dict[str, list[str]] = {}
    link_kinds: dict[str, set[str]] = {}
    # A main-road lane may give way on one link only (its left turn): the line names those links.
    minor_links: dict[str, list[str]] = {}
    # The incoming lanes whose links the junction lets go before those minor links.
    priority_lanes: dict[str, set[str]] = {}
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
            shapes[lane_id] = shape
            succ: list[str] = []
            kinds: set[str] = set()
            links: list[str] = []
            for conn in lane.getOutgoing():
                via = conn.getViaLaneID()
                target = via or conn.getToLane().getID()
                if target not in succ:
                    succ.append(target)
                if conn.getTLSID():
                    kinds.add("traffic_light")
                    links.append(target)
                elif conn.getState() in MINOR_STATES:
                    kinds.add(MINOR_STATES[conn.getState()])
                    links.append(target)
                    priority_lanes.setdefault(lane_id, set()).update(_prohibitor_lanes(conn))
            successors[lane_id] = succ
            if kinds and edge.getFunction() != "internal":
                link_kinds[lane_id] = kinds
                minor_links[lane_id] = links
    if not shapes:
        raise MapLoadError(f"{path}: no lane a passenger car may use")

    predecessors: dict[str, list[str]] = {k: [] for k in shapes}
    for lane_id, succ in successors.items():
        successors[lane_id] = [s for s in succ if s in shapes]
        for s in successors[lane_id]:
            predecessors[s].append(lane_id)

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
                successors=tuple(successors[lane_id]),
                predecessors=tuple(predecessors[lane_id]),
                left=left if left in ids else None,
                right=right if right in ids else None,
                speed_limit=min(speed, 100.0) if speed > 0 else params.default_speed_limit,
                width=min(width, 20.0) if width > 0 else params.default_lane_width,
                is_junction=internal,
            )

    stops = []
    for lane_id, kinds in link_kinds.items():
        kind = next(k for k in KIND_ORDER if k in kinds)
        pose, _ = pose_on_lane(shapes[lane_id], None)
        links = tuple(s for s in minor_links[lane_id] if s in shapes)
        stops.append(
            StopLineData(
                id=f"stop:{lane_id}",
                lane=lane_id,
                pose=pose,
                kind=kind,
                source=lane_id,
                yield_links=None if set(links) == set(successors[lane_id]) else links,
                # a traffic light's line has no fixed priority; a line whose junction names no
                # prohibitor is left unknown rather than "gives way to nobody"
                right_of_way_lanes=tuple(sorted(priority_lanes[lane_id] & shapes.keys()))
                if kind != "traffic_light" and priority_lanes.get(lane_id)
                else None,
            )
        )

    junctions = [n for n in net.getNodes() if n.getType() not in ("dead_end",) and n.getIncoming() and n.getOutgoing()]
    if not junctions:
        warnings.append(f"{path.name}: network has no junctions: no stop lines, routes never leave their edge")
    elif not stops:
        warnings.append(f"{path.name}: no link gives way anywhere (all major, right-before-left or unregulated)")
    map_id = path.name.removesuffix(".xml").removesuffix(".net")[:128] or "map"
    return MapModel(map_id=map_id, lanes=lanes, stop_lines=stops, warnings=warnings, source_format="sumo")


def _prohibitor_lanes(conn) -> set[str]:
    """The incoming lanes of the links that the junction lets go before ``conn`` (its
    ``<request response>`` bits, through sumolib's ``Node.forbids``)."""
    node = conn.getFrom().getToNode()
    return {
        other.getFromLane().getID()
        for other in node.getConnections()
        if other is not conn and node.forbids(other, conn)
    }
