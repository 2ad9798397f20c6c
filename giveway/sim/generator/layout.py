"""A generated give-way area before netconvert: nodes, edges, connections, ego's route and
the priority streams, as plain data; ``write`` turns it into netconvert's plain XML files."""

import math
from dataclasses import dataclass, field
from pathlib import Path

LANE_WIDTH = 3.2  # [m] SUMO's default lane width


@dataclass(frozen=True)
class Node:
    id: str
    x: float
    y: float
    type: str = "priority"  # netconvert node type: priority, priority_stop, dead_end, ...


@dataclass(frozen=True)
class Edge:
    id: str
    frm: str
    to: str
    lanes: int
    speed: float  # [m/s]
    priority: int
    shape: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class Connection:
    frm: str
    to: str
    from_lane: int
    to_lane: int


@dataclass(frozen=True)
class Stream:
    """Vehicles on one route; ``weight`` × the episode's priority flow is its flow [veh/h].
    ``lane`` is SUMO's departLane (an index, or ``best``)."""

    edges: tuple[str, ...]
    weight: float
    lane: str = "best"


@dataclass
class Layout:
    family: str
    nodes: list[Node]
    edges: list[Edge]
    ego_edges: tuple[str, ...]
    ego_lane: str
    streams: list[Stream]
    connections: list[Connection] = field(default_factory=list)
    roundabout: tuple[tuple[str, ...], tuple[str, ...]] | None = None  # (nodes, edges)
    drawn: dict[str, object] = field(default_factory=dict)  # the seeded parameters, for people
    density: tuple[float, float] = (200.0, 1500.0)  # [veh/h] range of the priority flow

    def write(self, folder: Path, stem: str) -> None:
        """``stem``.nod.xml, .edg.xml and (when there are connections) .con.xml in ``folder``."""
        folder.mkdir(parents=True, exist_ok=True)
        nodes = [f'    <node id="{n.id}" x="{n.x:.2f}" y="{n.y:.2f}" type="{n.type}"/>' for n in self.nodes]
        (folder / f"{stem}.nod.xml").write_text("<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n")
        edges = [_edge_xml(e) for e in self.edges]
        if self.roundabout is not None:
            rn, re_ = self.roundabout
            edges.append(f'    <roundabout nodes="{" ".join(rn)}" edges="{" ".join(re_)}"/>')
        (folder / f"{stem}.edg.xml").write_text("<edges>\n" + "\n".join(edges) + "\n</edges>\n")
        con = folder / f"{stem}.con.xml"
        if self.connections:
            lines = [
                f'    <connection from="{c.frm}" to="{c.to}" fromLane="{c.from_lane}" toLane="{c.to_lane}"/>'
                for c in self.connections
            ]
            con.write_text("<connections>\n" + "\n".join(lines) + "\n</connections>\n")
        elif con.exists():
            con.unlink()


def _edge_xml(e: Edge) -> str:
    shape = ""
    if e.shape:
        shape = ' shape="' + " ".join(f"{x:.2f},{y:.2f}" for x, y in e.shape) + '"'
    return (
        f'    <edge id="{e.id}" from="{e.frm}" to="{e.to}" priority="{e.priority}" '
        f'numLanes="{e.lanes}" speed="{e.speed:.2f}"{shape}/>'
    )


def polar(r: float, angle: float) -> tuple[float, float]:
    """(x, y) [m] at distance ``r`` [m] and ``angle`` [rad] from the origin."""
    return r * math.cos(angle), r * math.sin(angle)


def arc(r: float, start: float, end: float, step: float = math.radians(8.0)) -> tuple[tuple[float, float], ...]:
    """Points of a counter-clockwise arc of radius ``r`` from angle ``start`` to ``end`` [rad]."""
    while end <= start:
        end += 2 * math.pi
    n = max(2, math.ceil((end - start) / step) + 1)
    return tuple(polar(r, start + (end - start) * k / (n - 1)) for k in range(n))
