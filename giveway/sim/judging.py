"""The referee's side of an episode: its Monitor built for ego's route, fed SUMO's state after
every step, and at the end SUMO's output files and the monitor's findings judged into a Result."""

from pathlib import Path
from typing import Any

import libsumo as traci
import sumolib

from giveway.sim import referee
from giveway.sim.params import RefereeParams
from giveway.sim.results import Result, Trace
from giveway.sim.route import LaneRoute
from giveway.sim.scenarios import Scenario


def monitor_for(
    net: sumolib.net.Net, route: LaneRoute, params: RefereeParams, ego: str
) -> referee.Monitor:
    """A referee Monitor of the yield areas on ego's route."""
    return referee.Monitor(
        params,
        [
            referee.Area(
                a.junction,
                a.stop_s,
                a.exit_s,
                frozenset(a.foe_edges),
                frozenset(a.foe_internal),
                net.getLane(a.incoming_lane).getEdge().getID(),
                frozenset(a.foe_links),
            )
            for a in route.areas
        ],
        ego,
    )


def watch(monitor: referee.Monitor, route: LaneRoute, ego: str, trace: Trace | None) -> bool:
    """Feed the monitor SUMO's state after a step (and the others' tracks to ``trace``);
    False when ego has left the simulation and there was nothing to feed."""
    ids = traci.vehicle.getIDList()
    if ego not in ids:
        return False
    t = traci.simulation.getTime()
    lane_id = traci.vehicle.getLaneID(ego)
    s = route.position(lane_id, traci.vehicle.getLanePosition(ego))
    leader = traci.vehicle.getLeader(ego, 10.0)
    others = []
    rng = monitor.params.disturb_range
    for vid in ids:
        if vid == ego:
            continue
        lane = traci.vehicle.getLaneID(vid)
        lead = traci.vehicle.getLeader(vid, rng)
        edges, at = traci.vehicle.getRoute(vid), traci.vehicle.getRouteIndex(vid)
        others.append(
            referee.Other(
                vid,
                traci.vehicle.getRoadID(vid),
                lane,
                traci.vehicle.getLanePosition(vid),
                traci.lane.getLength(lane),
                traci.vehicle.getSpeed(vid),
                traci.vehicle.getAcceleration(vid),
                lead[0] if lead else None,
                lead[1] if lead else None,
                edges[at + 1] if 0 <= at < len(edges) - 1 else None,
            )
        )
        if trace is not None:
            x, y = traci.vehicle.getPosition(vid)
            trace.others.setdefault(vid, []).append((x, y))
    monitor.update(t, s, traci.vehicle.getSpeed(ego), bool(leader and leader[0]), others)
    return True


def judge(
    *,
    policy: str,
    scenario: Scenario,
    files: dict[str, Path],
    params: RefereeParams,
    note: str,
    stats: dict[str, Any],
    monitor: referee.Monitor | None,
) -> Result:
    """The episode's Result from SUMO's collision, SSM and trip files and the monitor (None
    when it was never fed: no disturbances and no unnecessary stops)."""
    p, sc = params, scenario
    collisions = referee.read_collisions(files["collision"], sc.ego_id)
    conflicts = referee.read_ssm(files["ssm"])
    bad = referee.serious(conflicts, p)
    trip = referee.read_trip(files["tripinfo"], sc.ego_id)
    arrived = trip is not None and trip["arrival"] >= 0
    through = trip["duration"] if arrived else None
    deadlock = not collisions and (
        not arrived or (through is not None and through > p.deadlock_s)
    )
    disturbances = len(monitor.disturbed) if monitor else 0
    unnecessary = len(monitor.unnecessary_stops) if monitor else 0
    ttcs = [c.min_ttc for c in conflicts if c.min_ttc is not None]
    dracs = [c.max_drac for c in conflicts if c.max_drac is not None]
    pets = [c.pet for c in conflicts if c.pet is not None]
    success = not collisions and not bad and disturbances == 0 and not deadlock
    return Result(
        policy,
        sc.name,
        sc.episode_seed,
        success,
        bool(collisions),
        len(collisions),
        len(bad),
        min(ttcs) if ttcs else None,
        max(dracs) if dracs else None,
        min(pets) if pets else None,
        disturbances,
        deadlock,
        unnecessary,
        through,
        stats["stale"],
        stats["steps"],
        sc.ego_depart,
        sc.density,
        note,
        [f"{v}@{t:.1f}:{a:.2f} ({why})" for v, (t, a, why) in monitor.disturbed.items()]
        if monitor
        else [],
    )
