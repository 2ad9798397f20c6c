"""Maps and traffic built in code for the prediction tests and benchmark (no map service needed)."""

import hashlib

import numpy as np

from giveway.geometry import point_at
from giveway.schemas.v1 import Lane, MapLanes, ObjectList, StopLine, StopLines, TrackedObject

LANE_WIDTH = 3.5


def polyline(points: np.ndarray, step: float = 1.0) -> list[tuple[float, float, float]]:
    """Waypoints (x, y, yaw) every ``step`` [m] along the given corner points."""
    from giveway.geometry import resample

    return [tuple(map(float, p)) for p in resample(np.asarray(points, float), step)]


def bezier(p0, p1, p2, n: int = 12) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)[:, None]
    p0, p1, p2 = (np.asarray(p, float) for p in (p0, p1, p2))
    return (1 - t) ** 2 * p0 + 2 * (1 - t) * t * p1 + t**2 * p2


def build_map(map_id: str, specs: list[dict]) -> MapLanes:
    """``specs``: dicts of Lane fields; predecessors are filled in from the successors."""
    preds: dict[str, list[str]] = {s["id"]: [] for s in specs}
    for s in specs:
        for nxt in s.get("successors", []):
            preds[nxt].append(s["id"])
    lanes = [Lane(**{"width": LANE_WIDTH, **s, "predecessors": preds[s["id"]]}) for s in specs]
    digest = hashlib.sha256(
        repr([(ln.id, ln.waypoints[0], ln.successors) for ln in lanes]).encode()
    ).hexdigest()
    return MapLanes(map_id=map_id, content_hash=digest[:16], lanes=lanes)


def _corner(p0, d0, p2, d2):
    """Where the entry ray and the exit ray meet (the control point of a turn)."""
    a = np.column_stack((d0, -d2))
    if abs(np.linalg.det(a)) < 1e-6:
        return 0.5 * (np.asarray(p0) + np.asarray(p2))
    t = np.linalg.solve(a, np.asarray(p2) - np.asarray(p0))[0]
    return np.asarray(p0) + t * np.asarray(d0)


def grid_map(
    n: int = 6, spacing: float = 100.0, setback: float = 10.0, step: float = 1.0
) -> MapLanes:
    """An ``n`` x ``n`` grid of two-way roads; every junction connects each approach straight,
    left and right (right-hand traffic)."""
    dirs = {"E": (1, 0), "W": (-1, 0), "N": (0, 1), "S": (0, -1)}
    half = LANE_WIDTH / 2
    roads: dict[tuple[int, int, str], dict] = {}
    for i in range(n):
        for j in range(n):
            for name, (dx, dy) in dirs.items():
                ti, tj = i + dx, j + dy
                if not (0 <= ti < n and 0 <= tj < n):
                    continue
                d = np.array([dx, dy], float)
                right = np.array([dy, -dx], float) * half
                a = np.array([i, j], float) * spacing + d * setback + right
                b = np.array([ti, tj], float) * spacing - d * setback + right
                roads[(i, j, name)] = {
                    "id": f"r{i}_{j}_{name}",
                    "a": a,
                    "b": b,
                    "d": d,
                    "to": (ti, tj),
                }
    specs = []
    connectors = []
    for road in roads.values():
        succ = []
        ti, tj = road["to"]
        for name in dirs:
            out = roads.get((ti, tj, name))
            if out is None or np.allclose(out["d"], -road["d"]):
                continue
            cid = f"j{ti}_{tj}_{road['id']}_{name}"
            ctrl = _corner(road["b"], road["d"], out["a"], out["d"])
            connectors.append(
                {
                    "id": cid,
                    "waypoints": polyline(bezier(road["b"], ctrl, out["a"]), step),
                    "successors": [out["id"]],
                    "speed_limit": 8.0,
                    "is_junction": True,
                }
            )
            succ.append(cid)
        specs.append(
            {
                "id": road["id"],
                "waypoints": polyline(np.array([road["a"], road["b"]]), step),
                "successors": succ,
                "speed_limit": 13.9,
            }
        )
    return build_map(f"grid{n}", specs + connectors)


def no_stop_lines(lanes: MapLanes) -> StopLines:
    return StopLines(map_id=lanes.map_id, content_hash=lanes.content_hash, stop_lines=[])


def stop_lines_at(lanes: MapLanes, lane_ids: list[str], kind: str = "yield") -> StopLines:
    by_id = {ln.id: ln for ln in lanes.lanes}
    lines = []
    for lid in lane_ids:
        x, y, yaw = by_id[lid].waypoints[-1]
        lines.append(
            StopLine(
                id=f"sl_{lid}",
                lane=lid,
                pose={"x": x, "y": y, "yaw": yaw},
                kind=kind,
                source="test",
            )
        )
    return StopLines(map_id=lanes.map_id, content_hash=lanes.content_hash, stop_lines=lines)


class GridTraffic:
    """Agents driving random routes through a grid map at constant speed, with pose noise."""

    def __init__(
        self, lanes: MapLanes, agents: int, seed: int = 1, route_length: float = 400.0
    ) -> None:
        rng = np.random.default_rng(seed)
        by_id = {ln.id: ln for ln in lanes.lanes}
        roads = [ln for ln in lanes.lanes if not ln.is_junction]
        self.lines = []
        for k in rng.integers(0, len(roads), agents):
            lane, parts, length = roads[k], [], 0.0
            while length < route_length and lane is not None:
                pts = np.asarray(lane.waypoints)[:, :2]
                parts.append(pts if not parts else pts[1:])
                length += float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
                lane = (
                    by_id[lane.successors[rng.integers(len(lane.successors))]]
                    if lane.successors
                    else None
                )
            self.lines.append(np.concatenate(parts))
        self.s = rng.uniform(0.0, 60.0, agents)
        self.v = rng.uniform(4.0, 13.0, agents)
        self.noise = np.random.default_rng(seed + 1)

    def objects(self, stamp: float) -> ObjectList:
        objs = []
        for k, (line, s, v) in enumerate(zip(self.lines, self.s, self.v, strict=True)):
            x, y, yaw = point_at(line, s + v * stamp)[0]
            n = self.noise.normal(0.0, 0.1, 3)
            objs.append(
                TrackedObject(
                    track_id=k,
                    x=x + n[0],
                    y=y + n[1],
                    yaw=float(yaw) + 0.02 * n[2],
                    v=v,
                    width=1.8,
                    length=4.5,
                )
            )
        return ObjectList(stamp=stamp, objects=objs)


def t_junction(step: float = 1.0) -> MapLanes:
    """Main road west to east through a T-junction at the origin; a right turn leads south.

    ``A`` (x -150..-10) splits into ``Js`` (straight, to ``B``) and ``Jr`` (radius-10 right
    turn, to ``C`` heading south)."""
    return build_map(
        "t_junction",
        [
            {
                "id": "A",
                "waypoints": polyline(np.array([[-150.0, 0.0], [-10.0, 0.0]]), step),
                "successors": ["Js", "Jr"],
                "speed_limit": 13.9,
            },
            {
                "id": "Js",
                "waypoints": polyline(np.array([[-10.0, 0.0], [10.0, 0.0]]), step),
                "successors": ["B"],
                "speed_limit": 13.9,
                "is_junction": True,
            },
            {
                "id": "Jr",
                "waypoints": polyline(arc(-10.0, -10.0, 10.0, np.pi / 2, 0.0), step),
                "successors": ["C"],
                "speed_limit": 8.0,
                "is_junction": True,
            },
            {
                "id": "B",
                "waypoints": polyline(np.array([[10.0, 0.0], [150.0, 0.0]]), step),
                "speed_limit": 13.9,
            },
            {
                "id": "C",
                "waypoints": polyline(np.array([[0.0, -10.0], [0.0, -150.0]]), step),
                "speed_limit": 13.9,
            },
        ],
    )


def arc(cx: float, cy: float, r: float, a0: float, a1: float, n: int = 24) -> np.ndarray:
    """Points on a circle from angle ``a0`` to ``a1`` [rad] (either direction)."""
    a = np.linspace(a0, a1, n)
    return np.column_stack((cx + r * np.cos(a), cy + r * np.sin(a)))


def roundabout(radius: float = 20.0, step: float = 1.0) -> MapLanes:
    """A counter-clockwise ring of four quarter lanes ``R0..R3``; at the end of each ``R{i}`` an
    exit ``X{i}`` bends right onto a straight outbound lane ``O{i}``."""
    specs = []
    for i in range(4):
        a0, a1 = i * np.pi / 2, (i + 1) * np.pi / 2
        specs.append(
            {
                "id": f"R{i}",
                "waypoints": polyline(arc(0.0, 0.0, radius, a0, a1), step),
                "successors": [f"R{(i + 1) % 4}", f"X{i}"],
                "speed_limit": 8.0,
                "is_junction": True,
            }
        )
        p0 = radius * np.array([np.cos(a1), np.sin(a1)])
        tangent = np.array([-np.sin(a1), np.cos(a1)])
        out = np.array([np.cos(a1), np.sin(a1)])
        p2 = p0 + 8.0 * tangent + 8.0 * out
        exit_pts = bezier(p0, p0 + 8.0 * tangent, p2, 16)
        far = p2 + 100.0 * out
        specs.append(
            {
                "id": f"X{i}",
                "waypoints": polyline(exit_pts, step),
                "successors": [f"O{i}"],
                "speed_limit": 8.0,
                "is_junction": True,
            }
        )
        specs.append(
            {"id": f"O{i}", "waypoints": polyline(np.array([p2, far]), step), "speed_limit": 13.9}
        )
    return build_map("roundabout", specs)
