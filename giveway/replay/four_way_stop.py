"""A small hand-made Lanelet2 map of a 4-way stop, built and written with ``lanelet2``, and
recordings of human traffic on it in the CSV layout of drone datasets: test data for
all-way stops in ``giveway replay`` where no real recording is at hand.

    python -m giveway.replay.four_way_stop --out DIR [--origin 49.0,8.4]

writes ``four_way_stop.osm`` and ``four_way_stop.csv`` into DIR. The map is written as public
datasets ship theirs: one ``AllWayStop`` regulatory element whose members are the four
approach lanelets with their stop lines, no centerlines, no ``turn_direction`` or junction
tags. Arms are numbered counter-clockwise from the south (0 south, 1 east, 2 north, 3 west);
right-hand traffic, 3.5 m lanes, the junction 12 m across.

The recording (see ``recording``): the car from the east (track 2) stops first and crosses
first, just when a car from the south that did not stop would cross; the car from the
west (track 3) stops next; the human from the south (track 1) stops 1.6 s after it, 1 m past
its line, waits for track 3 to cross and goes; the car from the north (track 4) stops 1.9 s
after the human and turns left once the human is through.
"""

import argparse
import math
from pathlib import Path

import numpy as np

from giveway.replay.synth import Plan, drive
from giveway.replay.tracks import Recording, write_csv

ORIGIN = (49.0, 8.4)
HALF = 6.0  # [m] centre of the junction to its edge (the stop lines)
WIDTH = 3.5  # [m] lane width
ARM = 60.0  # [m] length of an approach
ARC_STEP = 8  # segments of a turning lanelet's bounds
TURNS = {"straight": 2, "left": 3, "right": 1}  # arm reached, counted counter-clockwise


def _rot(k: int, pts: np.ndarray) -> np.ndarray:
    """``pts`` (n, 2) of the south arm turned to arm ``k``."""
    c, s = math.cos(k * math.pi / 2.0), math.sin(k * math.pi / 2.0)
    return np.column_stack((pts[:, 0] * c - pts[:, 1] * s, pts[:, 0] * s + pts[:, 1] * c))


def _line(a: tuple[float, float], b: tuple[float, float]) -> np.ndarray:
    return np.array([a, b], dtype=float)


def _arc(centre: tuple[float, float], radius: float, start: float, end: float) -> np.ndarray:
    a = np.linspace(start, end, ARC_STEP + 1)
    return np.column_stack((centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)))


def bounds() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every lanelet's (left, right) bound in the map frame, by name: ``in_k``, ``out_k``,
    ``k_straight`` / ``k_left`` / ``k_right`` (the junction lanelets leaving arm k)."""
    h, w, far = HALF, WIDTH, HALF + ARM
    south = {
        "in": (_line((0.0, -far), (0.0, -h)), _line((w, -far), (w, -h))),
        "out": (_line((0.0, -h), (0.0, -far)), _line((-w, -h), (-w, -far))),
        "straight": (_line((0.0, -h), (0.0, h)), _line((w, -h), (w, h))),
        "left": (_arc((-h, -h), h, 0.0, math.pi / 2.0), _arc((-h, -h), h + w, 0.0, math.pi / 2.0)),
        "right": (_arc((h, -h), h, math.pi, math.pi / 2.0), _arc((h, -h), h - w, math.pi, math.pi / 2.0)),
    }
    out = {}
    for k in range(4):
        for name in ("in", "out"):
            out[f"{name}_{k}"] = tuple(_rot(k, b) for b in south[name])
        for turn in TURNS:
            out[f"{k}_{turn}"] = tuple(_rot(k, b) for b in south[turn])
    return out


def build_map(path: Path, origin: tuple[float, float] = ORIGIN) -> dict[str, int]:
    """Write the map to ``path`` (OSM, projected with a UTM projector at ``origin``); the
    lanelet ids by name."""
    import lanelet2
    from lanelet2.core import (
        AllWayStop,
        AttributeMap,
        Lanelet,
        LaneletMap,
        LaneletWithStopLine,
        LineString3d,
        Point3d,
    )
    from lanelet2.io import Origin
    from lanelet2.projection import UtmProjector

    ids = iter(range(1000, 1_000_000))
    points: dict[tuple[float, float], Point3d] = {}

    def point(x: float, y: float) -> Point3d:
        key = (round(x, 3), round(y, 3))  # shared ends make the routing graph's successors
        if key not in points:
            points[key] = Point3d(next(ids), float(x), float(y), 0.0)
        return points[key]

    def linestring(pts: np.ndarray, kind: str) -> LineString3d:
        return LineString3d(next(ids), [point(x, y) for x, y in pts], AttributeMap({"type": kind}))

    lmap = LaneletMap()
    lanelets: dict[str, Lanelet] = {}
    for name, (left, right) in bounds().items():
        attrs = {"type": "lanelet", "subtype": "road", "location": "urban", "one_way": "yes"}
        ll = Lanelet(next(ids), linestring(left, "line_thin"), linestring(right, "line_thin"), AttributeMap(attrs))
        lanelets[name] = ll
        lmap.add(ll)
    stops = []
    for k in range(4):
        line = linestring(_rot(k, _line((0.0, -HALF), (WIDTH, -HALF))), "stop_line")
        stops.append(LaneletWithStopLine(lanelets[f"in_{k}"], line))
    rule = AllWayStop(next(ids), AttributeMap({"type": "regulatory_element", "subtype": "all_way_stop"}), stops)
    for k in range(4):
        lanelets[f"in_{k}"].addRegulatoryElement(rule)
    lmap.add(rule)
    path.parent.mkdir(parents=True, exist_ok=True)
    lanelet2.io.write(str(path), lmap, UtmProjector(Origin(*origin)))
    return {name: ll.id for name, ll in lanelets.items()}


def route(arm: int, turn: str) -> list[str]:
    """The lanelet names of a drive from arm ``arm`` taking ``turn``."""
    return [f"in_{arm}", f"{arm}_{turn}", f"out_{(arm + TURNS[turn]) % 4}"]


def centreline(names: list[str]) -> np.ndarray:
    """The centre of a drive through the named lanelets, (n, 2) [m], without repeated points."""
    b = bounds()
    pts = []
    for name in names:
        left, right = b[name]
        mid = (left + right) / 2.0
        pts.extend(mid if not pts else mid[1:])
    return np.array(pts)


def stop_s(front_past: float, length: float = 4.5) -> float:
    """[m] along a drive from its start where a car's centre stands with its front
    ``front_past`` [m] past its arm's stop line (negative: before it)."""
    return ARM + front_past - length / 2.0


def recording() -> Recording:
    """The scene of the module docstring, at 10 Hz."""
    def car(track_id: int, arm: int, turn: str, *, t0: float, past: float, go: float) -> object:
        plan = Plan(speed=8.0, stop_at=stop_s(past), go_at=go, decel=2.0, accel=1.5)
        return drive(centreline(route(arm, turn)), plan, t0=t0, track_id=track_id)

    # 8 m/s, braking at 2 m/s² to the line: a stand 9.3 s after t0
    east = car(2, 1, "straight", t0=0.0, past=-0.5, go=9.8)  # in ego's way 11-14 s
    west = car(3, 3, "straight", t0=6.0, past=0.3, go=17.0)  # stops 1.6 s before the human
    human = car(1, 0, "straight", t0=7.6, past=1.0, go=22.5)  # a car not stopping: 11.5-13 s in the crossing
    north = car(4, 2, "left", t0=9.5, past=-0.8, go=27.0)  # stops 1.9 s after the human
    return Recording(source="four_way_stop", tracks={t.track_id: t for t in (human, east, west, north)})


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m giveway.replay.four_way_stop", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--origin", default=f"{ORIGIN[0]},{ORIGIN[1]}", metavar="LAT,LON")
    args = p.parse_args(argv)
    lat, lon = (float(v) for v in args.origin.split(","))
    build_map(args.out / "four_way_stop.osm", (lat, lon))
    write_csv(recording(), args.out / "four_way_stop.csv")
    print(args.out / "four_way_stop.osm")
    print(args.out / "four_way_stop.csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
