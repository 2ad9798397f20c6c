"""Ego's path as lanes of a SUMO network: incoming lane -> internal (via) lanes -> outgoing lane ...

Coordinates are the network's own x/y (``lane.getShape()``), the same frame the map
service publishes, so EgoRoute waypoints and lane ids line up with map/lanes.
"""

from dataclasses import dataclass, field

import numpy as np
import sumolib

from giveway.geometry import arc_lengths, headings
from giveway.schemas.v1 import EgoRoute

# Link states of a connection whose vehicles must give way (SUMO: m minor, s stop, w all-way stop).
YIELD_STATES = frozenset("msw")


@dataclass(frozen=True)
class YieldArea:
    junction: str
    incoming_lane: str  # its end is the yield stop line
    internal_lanes: tuple[str, ...]
    outgoing_lane: str
    stop_s: float  # [m] along the route (lane lengths) where the incoming lane ends
    exit_s: float  # [m] along the route where the outgoing lane begins
    foe_edges: tuple[str, ...]  # incoming edges with a major (priority) link at the junction
    foe_internal: tuple[str, ...]  # internal lanes of those major links
    foe_links: tuple[tuple[str, str], ...] = ()  # (from edge, to edge) of those major links


@dataclass
class LaneRoute:
    lanes: list[str]
    offsets: dict[str, float]  # [m] route position (SUMO lane lengths) where each lane begins
    areas: list[YieldArea] = field(default_factory=list)

    def position(self, lane: str, lane_pos: float) -> float | None:
        start = self.offsets.get(lane)
        return None if start is None else start + lane_pos


def lane_route(net: sumolib.net.Net, edges: list[str], first_lane: str) -> LaneRoute:
    """Lanes ego drives along ``edges`` from ``first_lane`` (raises if edges are not connected)."""
    lane = net.getLane(first_lane)
    lanes = [first_lane]
    areas: list[YieldArea] = []
    s = lane.getLength()
    offsets = {first_lane: 0.0}
    start = edges.index(lane.getEdge().getID()) if not first_lane.startswith(":") else 0
    for nxt_id in edges[start + 1 :]:
        nxt = net.getEdge(nxt_id)
        conns = lane.getEdge().getConnections(nxt)
        if not conns:
            raise ValueError(f"no connection from {lane.getEdge().getID()} to {nxt_id}")
        same = [c for c in conns if c.getFromLane().getID() == lane.getID()]
        conn = (same or conns)[0]
        if not same:
            # ego must change lanes before this junction: the route starts on the connecting lane
            offsets.pop(lanes[-1])
            lane = conn.getFromLane()
            lanes[-1] = lane.getID()
            offsets[lane.getID()] = s - lane.getLength()
        stop_s = s
        internal: list[str] = []
        via = conn.getViaLaneID()
        while via:
            vl = net.getLane(via)
            internal.append(via)
            offsets[via] = s
            lanes.append(via)
            s += vl.getLength()
            outs = [c for c in vl.getOutgoing() if c.getToLane().getID().startswith(":")]
            via = outs[0].getToLane().getID() if outs else ""
        lane = conn.getToLane()
        if conn.getState() in YIELD_STATES:
            foes, foe_internal, foe_links = _major_links(net, conn)
            areas.append(
                YieldArea(
                    conn.getFrom().getToNode().getID(),
                    conn.getFromLane().getID(),
                    tuple(internal),
                    lane.getID(),
                    stop_s,
                    s,
                    foes,
                    foe_internal,
                    foe_links,
                )
            )
        offsets[lane.getID()] = s
        lanes.append(lane.getID())
        s += lane.getLength()
    return LaneRoute(lanes, offsets, areas)


def _major_links(
    net: sumolib.net.Net, ego_conn: sumolib.net.connection.Connection
) -> tuple[tuple, tuple, tuple]:
    """Incoming edges of ego's junction with a major link ('M') that SUMO's junction logic
    makes a foe of ego's link, and those links' internal lanes. A major link that is no foe
    (a roundabout's exit beside ego's entry) does not meet ego: its vehicles' braking is
    theirs, not a disturbance."""
    junction = ego_conn.getFrom().getToNode()
    ego_index = junction.getLinkIndex(ego_conn)

    def foe(c: sumolib.net.connection.Connection) -> bool:
        index = junction.getLinkIndex(c)
        if ego_index < 0 or index < 0 or not junction.hasFoes():
            return True  # no request table to tell: count it
        return junction.areFoes(ego_index, index)

    edges: list[str] = []
    internal: list[str] = []
    links: list[tuple[str, str]] = []
    for edge in junction.getIncoming():
        if edge.getID().startswith(":") or edge.getID() == ego_conn.getFrom().getID():
            continue
        majors = [
            c
            for nxt in edge.getOutgoing()
            for c in edge.getConnections(nxt)
            if c.getState() == "M" and foe(c)
        ]
        if majors and edge.getID() not in edges:
            edges.append(edge.getID())
        for c in majors:
            links.append((edge.getID(), c.getTo().getID()))
            via = c.getViaLaneID()
            while via:
                internal.append(via)
                outs = [
                    o
                    for o in net.getLane(via).getOutgoing()
                    if o.getToLane().getID().startswith(":")
                ]
                via = outs[0].getToLane().getID() if outs else ""
    return tuple(edges), tuple(dict.fromkeys(internal)), tuple(dict.fromkeys(links))


def ego_route_message(net: sumolib.net.Net, route: LaneRoute, stamp: float) -> EgoRoute:
    """EgoRoute along the lanes' shapes; each waypoint carries the lane it belongs to."""
    xs: list[tuple[float, float]] = []
    ids: list[str] = []
    for lane_id in route.lanes:
        for x, y in net.getLane(lane_id).getShape():
            if xs and abs(xs[-1][0] - x) < 1e-6 and abs(xs[-1][1] - y) < 1e-6:
                continue  # lanes meet in a shared point: keep it once, on the earlier lane
            xs.append((float(x), float(y)))
            ids.append(lane_id)
    pts = np.asarray(xs, dtype=float)
    yaw = headings(pts)
    s = arc_lengths(pts)
    waypoints = [(float(x), float(y), float(a)) for (x, y), a in zip(pts, yaw, strict=True)]
    return EgoRoute(
        stamp=stamp, waypoints=waypoints, lane_ids=ids, arc_length=[float(v) for v in s]
    )
