"""Hand-built recordings on a Lanelet2 map, in the CSV layout of recorded traffic: test data
for `giveway replay` where no real recording is at hand.

    python -m giveway.replay.synth --map MAP.osm --origin 49.0,8.4 --out DIR

writes ``yield_cross.csv`` on the Lanelet2 project's example map: a human (track 1) comes to
the yield line of lanelet 45014 while a priority car (track 2) crosses its path on the main
road just when an ego that did not yield would; the human stands, a second priority car
(track 3) crosses 3 s after it has stopped, the human goes 1.5 s after that; a third (track 4)
passes well behind.
"""

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from giveway.geometry import arc_lengths
from giveway.replay.contact import path_crossing
from giveway.replay.longitudinal import Centreline
from giveway.replay.route_path import lane_path
from giveway.replay.tracks import Recording, Track, write_csv
from giveway.schemas.v1 import MapLanes

DT = 0.1  # [s] the recordings' 10 Hz

# the example map's junction: the minor road north through lanelet 45014's yield line, the
# main road east across it
EXAMPLE_MINOR = ["45010", "45014", "45018", "45022", "45026", "45030", "45054", "45056", "45058"]
EXAMPLE_MAIN = ["44962", "44968", "44978", "44980", "44992", "45116", "45166"]


@dataclass(frozen=True)
class Plan:
    """A driver's speed over a path: cruise at ``speed``; with ``stop_at`` [m] brake at
    ``decel`` to stand there until ``go_at`` [s], then accelerate at ``accel`` back to it."""

    speed: float  # [m/s]
    stop_at: float | None = None
    go_at: float = 0.0
    decel: float = 2.5  # [m/s²]
    accel: float = 2.0  # [m/s²]


def drive(path: np.ndarray, plan: Plan, *, t0: float, track_id: int, size=(4.5, 1.8), kind="car") -> Track:
    """A track along ``path`` ((n, 2) [m]) from ``t0`` [s] until its end, following ``plan``."""
    length = float(arc_lengths(path)[-1])
    t, s, v = [t0], [0.0], [plan.speed]
    while s[-1] < length and len(t) < 100_000:
        speed = _speed(plan, s=s[-1], v=v[-1], t=t[-1])
        s.append(s[-1] + 0.5 * (v[-1] + speed) * DT)
        t.append(round(t[-1] + DT, 6))
        v.append(speed)
    line = Centreline(path)
    poses = np.array([line.pose_at(si) for si in s])
    speed = np.array(v)
    return Track(
        track_id=track_id,
        object_class=kind,
        length=size[0],
        width=size[1],
        t=np.array(t),
        x=poses[:, 0],
        y=poses[:, 1],
        vx=speed * np.cos(poses[:, 2]),
        vy=speed * np.sin(poses[:, 2]),
        yaw=poses[:, 2],
        frames=np.rint(np.array(t) / DT).astype(np.int64),
    )


def _speed(plan: Plan, *, s: float, v: float, t: float) -> float:
    if plan.stop_at is not None and t < plan.go_at:
        left = plan.stop_at - s
        if left <= 0.05:
            return 0.0
        brake = math.sqrt(2.0 * plan.decel * left)
        return max(0.0, min(v, brake, v + plan.accel * DT))
    return min(plan.speed, v + plan.accel * DT)


def yield_cross(lanes: MapLanes) -> Recording:
    """The example map's scene of the module docstring."""
    minor, _ = lane_path(lanes, EXAMPLE_MINOR)
    main, _ = lane_path(lanes, EXAMPLE_MAIN)
    line = float(arc_lengths(lane_path(lanes, EXAMPLE_MINOR[:2])[0])[-1])  # 45014's end
    cross = _crossing(minor, main)
    # the first priority car reaches the crossing when ego would if it did not yield
    # (8 m/s, then up to the lane's 13.9 m/s at 2 m/s²)
    at_cross = _time_to(cross[0], v0=8.0, accel=2.0, vmax=13.9)
    # the human starts late enough for the priority car to start on the map at t >= 0
    t_human = max(0.0, round(cross[1] / 12.0 - at_cross + 0.05, 1))
    at_cross += t_human
    t2 = round(at_cross - cross[1] / 12.0, 1)  # on the recording's 10 Hz grid
    # the human stands with its front 0.5 m before the line (track states are the centre)
    stop = Plan(speed=8.0, stop_at=line - 2.75, go_at=math.inf)
    standing = drive(minor, stop, t0=t_human, track_id=1)
    stood = float(standing.t[np.argmax(np.hypot(standing.vx, standing.vy) < 0.05)])
    # the second car crosses 3 s after the human has come to a stand; it goes 1.5 s after it
    t3 = round(stood + 3.0 - cross[1] / 12.0, 1)
    human = drive(minor, Plan(speed=8.0, stop_at=line - 2.75, go_at=stood + 4.5), t0=t_human, track_id=1)
    first = drive(main, Plan(speed=12.0), t0=t2, track_id=2)
    second = drive(main, Plan(speed=12.0), t0=t3, track_id=3)
    third = drive(main, Plan(speed=12.0), t0=t3 + 14.0, track_id=4)
    return Recording(source="yield_cross", tracks={1: human, 2: first, 3: second, 4: third})


def _time_to(distance: float, *, v0: float, accel: float, vmax: float) -> float:
    """[s] to drive ``distance`` [m] from ``v0`` accelerating at ``accel`` up to ``vmax``."""
    ramp = (vmax - v0) / accel
    ramp_s = v0 * ramp + 0.5 * accel * ramp**2
    if distance <= ramp_s:
        return (-v0 + math.sqrt(v0**2 + 2.0 * accel * distance)) / accel
    return ramp + (distance - ramp_s) / vmax


def _crossing(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    hit = path_crossing(a, b)
    if hit is None:
        raise ValueError("the two paths do not cross")
    return hit


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m giveway.replay.synth", description=__doc__.split("\n\n")[0])
    p.add_argument("--map", required=True, type=Path)
    p.add_argument("--origin", required=True, metavar="LAT,LON")
    p.add_argument("--out", required=True, type=Path)
    args = p.parse_args(argv)
    from giveway.services.map import MapParams, load_map

    lat, lon = (float(v) for v in args.origin.split(","))
    lanes, _ = load_map(args.map, MapParams(lanelet2_origin=(lat, lon))).to_messages()
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(yield_cross(lanes), args.out / "yield_cross.csv")
    print(args.out / "yield_cross.csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

