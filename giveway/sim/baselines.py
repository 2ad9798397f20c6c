"""The baseline policies the pipeline is compared with: ``never-yield`` drives the lane's
speed limit, ``always-stop`` brakes for each yield line on ego's route, waits there and goes;
``sumo`` commands nothing (SUMO's own junction model drives ego)."""

import math

import libsumo as traci

from giveway.sim.params import SimParams
from giveway.sim.route import LaneRoute

BASELINES = ("never-yield", "always-stop")  # the baselines that command a speed


def baseline_speed(
    policy: str,
    *,
    s: float,
    speed_limit: float,
    route: LaneRoute,
    waited: dict[str, float],
    t: float,
    front_gap: float,
    decel: float,
    wait_s: float,
    stopped_speed: float,
    speed: float,
) -> float:
    """never-yield: lane speed; always-stop: brake for each yield line, wait ``wait_s``, go."""
    if policy == "never-yield":
        return speed_limit
    for area in route.areas:
        d = area.stop_s - s - front_gap
        if area.incoming_lane in waited and t - waited[area.incoming_lane] >= wait_s:
            continue
        if d < -1.0:
            continue
        if d <= 0.5 and speed < stopped_speed:
            waited.setdefault(area.incoming_lane, t)
            return 0.0
        return min(speed_limit, math.sqrt(2.0 * decel * max(0.0, d)))
    return speed_limit


def baseline_command(
    *,
    policy: str,
    lane_id: str,
    s: float | None,
    route: LaneRoute,
    waited: dict[str, float],
    t: float,
    speed: float,
    params: SimParams,
) -> float:
    """The speed ``policy`` commands this step, ego on ``lane_id`` at ``s`` [m] along ``route``."""
    limit = traci.lane.getMaxSpeed(lane_id)
    return baseline_speed(
        policy,
        s=s if s is not None else 0.0,
        speed_limit=limit,
        route=route,
        waited=waited,
        t=t,
        front_gap=0.0,
        decel=params.baselines.comfort_decel,
        wait_s=params.baselines.always_stop_wait,
        stopped_speed=params.referee.stopped_speed,
        speed=speed,
    )
