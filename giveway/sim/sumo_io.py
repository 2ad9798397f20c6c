"""SUMO through libsumo: an episode's command line and output files, poses and turn signals
as SUMO states them, and the reads of ego the episode loop makes each step."""

import math
from dataclasses import dataclass
from pathlib import Path

import libsumo as traci
import sumolib

from giveway.sim.route import LaneRoute, lane_route
from giveway.sim.scenarios import Scenario


def sumo_files(outdir: Path, policy: str, scenario: Scenario) -> dict[str, Path]:
    stem = f"{policy}_{scenario.stem}-{scenario.episode_seed}"
    return {k: outdir / f"{stem}.{k}.xml" for k in ("ssm", "collision", "tripinfo")}


def sumo_args(scenario: Scenario, files: dict[str, Path], step: float) -> list[str]:
    ego = scenario.ego_id
    return [
        "sumo",
        "-n",
        str(scenario.net),
        "-r",
        str(scenario.routes),
        "--step-length",
        f"{step}",
        "--seed",
        str(scenario.sumo_seed),
        "--collision.action",
        "warn",
        "--collision.check-junctions",
        "true",
        "--collision-output",
        str(files["collision"]),
        "--device.ssm.explicit",
        ego,
        "--device.ssm.measures",
        "TTC DRAC PET",
        "--device.ssm.thresholds",
        "3.0 3.0 2.0",
        "--device.ssm.file",
        str(files["ssm"]),
        "--tripinfo-output",
        str(files["tripinfo"]),
        "--tripinfo-output.write-unfinished",
        "true",
        "--device.tripinfo.probability",
        "0",
        "--device.tripinfo.explicit",
        ego,
        "--no-step-log",
        "true",
        "--no-warnings",
        "true",
        "--time-to-teleport",
        "-1",
    ]


def turn_signal(bits: int) -> str:
    """SUMO's signal bits (TraCI: 1 right indicator, 2 left, 4 hazard lights) as perceived."""
    right, left = bool(bits & 1), bool(bits & 2)
    if bits & 4 or (right and left):
        return "hazard"
    return "right" if right else "left" if left else "off"


def center_pose(
    front: tuple[float, float], angle_deg: float, length: float
) -> tuple[float, float, float]:
    """SUMO's position is the front bumper and its angle is degrees clockwise from north."""
    yaw = math.radians(90.0 - angle_deg)
    return front[0] - 0.5 * length * math.cos(yaw), front[1] - 0.5 * length * math.sin(yaw), yaw


@dataclass(frozen=True)
class EgoSample:
    """Ego as SUMO has it at one step."""

    lane_id: str
    s: float | None  # [m] along its route; None off it
    speed: float  # [m/s]
    x: float  # [m] centre
    y: float
    yaw: float  # [rad]


def ego_size(ego: str) -> tuple[float, float, float]:
    """[m] length, width and height of ego's vehicle type."""
    ego_type = traci.vehicle.getTypeID(ego)
    length, width = traci.vehicletype.getLength(ego_type), traci.vehicletype.getWidth(ego_type)
    height = traci.vehicletype.getHeight(ego_type)
    return length, width, height


def wait_for_ego(ego: str, give_up_at: float) -> float | None:
    """Step SUMO until ego is inserted; its departure time [s], or None past ``give_up_at``."""
    while ego not in traci.vehicle.getIDList():
        if traci.simulation.getTime() > give_up_at:
            return None
        traci.simulationStep()
    return traci.simulation.getTime()


def read_ego(
    net: sumolib.net.Net, ego: str, route: LaneRoute, length: float
) -> tuple[LaneRoute, EgoSample]:
    """Ego's lane, position along its route (the route rebuilt from ego's lane when SUMO took
    it off the one known), speed and centre pose; the route it is on."""
    lane_id = traci.vehicle.getLaneID(ego)
    if lane_id not in route.offsets and not lane_id.startswith(":"):
        route = lane_route(
            net,
            list(traci.vehicle.getRoute(ego))[traci.vehicle.getRouteIndex(ego) :],
            lane_id,
        )
    s = route.position(lane_id, traci.vehicle.getLanePosition(ego))
    speed = traci.vehicle.getSpeed(ego)
    x, y, yaw = center_pose(traci.vehicle.getPosition(ego), traci.vehicle.getAngle(ego), length)
    return route, EgoSample(lane_id=lane_id, s=s, speed=speed, x=x, y=y, yaw=yaw)


def ego_collisions(ego: str) -> list:
    """SUMO's collisions of the last step that involve ego."""
    return [c for c in traci.simulation.getCollisions() if ego in (c.collider, c.victim)]
