"""One episode in SUMO: ego driven by a policy, every other vehicle by SUMO, judged by the referee.

Policies: ``giveway`` (the real pipeline over Zenoh, through a :class:`PipelineLink`),
``never-yield``, ``always-stop`` (stop at the line, wait, go) and ``sumo`` (SUMO's own
junction model drives ego). All run on the same episodes and the same referee.

The loop of each step: read ego (``sumo_io``), ask the policy for a speed
(``pipeline_policy`` with ``perception``, or ``baselines``), command it and step SUMO, look
for ego's collisions and feed the referee (``judging``); at the end judge SUMO's files.
"""

import random
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import libsumo as traci
import sumolib

from giveway.sim import referee
from giveway.sim.baselines import BASELINES, baseline_command
from giveway.sim.judging import judge, monitor_for, watch
from giveway.sim.params import SimParams
from giveway.sim.perception import Perception
from giveway.sim.pipeline import PipelineLink
from giveway.sim.pipeline_policy import PipelinePolicy
from giveway.sim.results import Result, Trace
from giveway.sim.route import LaneRoute, lane_route
from giveway.sim.scenarios import Scenario
from giveway.sim.sumo_io import (
    EgoSample,
    ego_collisions,
    ego_size,
    read_ego,
    sumo_args,
    sumo_files,
    wait_for_ego,
)
from giveway.sim.warmup import WARMUP_LEAD

POLICIES = ("giveway", "never-yield", "always-stop", "sumo")

Event = Callable[[str], None]


@dataclass
class Drive:
    """What the loop of one episode carries from step to step."""

    net: sumolib.net.Net
    ego: str
    depart: float  # [s] simulation time ego was inserted
    size: tuple[float, float, float]  # [m] ego's length, width, height
    route: LaneRoute
    monitor: referee.Monitor
    perception: Perception
    stats: dict[str, Any]
    waited: dict[str, float]  # always-stop: incoming lane -> when ego stopped at its line
    collided_at: float | None = None


class Episode:
    """One scenario run once under one policy: ``run()`` drives it and returns its Result."""

    def __init__(
        self,
        scenario: Scenario,
        policy: str,
        params: SimParams,
        outdir: Path,
        *,
        link: PipelineLink | None = None,
        clock: str = "lockstep",
        noise: str = "none",
        stamp_base: float = 0.0,
        on_event: Event | None = None,
        trace: Trace | None = None,
        health: Callable[[], list[str]] | None = None,
    ) -> None:
        if policy not in POLICIES:
            raise ValueError(f"unknown policy {policy!r}; known: {', '.join(POLICIES)}")
        if policy == "giveway" and link is None:
            raise ValueError("the giveway policy needs a pipeline on the bus (a PipelineLink)")
        if noise not in params.noise:
            raise ValueError(
                f"unknown noise profile {noise!r}; sim.yaml defines {sorted(params.noise)}"
            )
        self.scenario, self.policy, self.params, self.link = scenario, policy, params, link
        self.clock, self.stamp_base = clock, stamp_base
        self.noise = params.noise[noise]
        self.files = sumo_files(outdir, policy, scenario)
        self.emit = on_event or (lambda _msg: None)
        self.trace = trace
        self.health = health or (lambda: [])
        self.perception: Perception | None = None
        self.live_from: float | None = None  # first pipeline stamp of the episode after the warm-up
        # [s] wall time per lockstep round trip (not in the verdict)
        self.answer_wall: list[float] = []
        # the referee's monitor once it has been fed a step (None: nothing to judge it by)
        self.monitor: referee.Monitor | None = None
        self.pipeline: PipelinePolicy | None = None
        if policy == "giveway" and link is not None:
            self.pipeline = PipelinePolicy(
                link,
                clock=clock,
                bridge=params.bridge,
                emit=self.emit,
                trace=trace,
                answer_wall=self.answer_wall,
            )

    def vehicle_of(self, track_id: int) -> str | None:
        """The SUMO vehicle id behind a track id of this episode (for people reading decisions)."""
        if self.perception is None:
            return None
        return next((v for v, t in self.perception.ids.items() if t == track_id), None)

    def run(self) -> Result:
        sc, bp = self.scenario, self.params.bridge
        net = sumolib.net.readNet(str(sc.net), withInternal=True)
        traci.start(sumo_args(sc, self.files, bp.step_length))
        try:
            note, stats = self._loop(net)
        finally:
            traci.close()
        return judge(
            policy=self.policy,
            scenario=sc,
            files=self.files,
            params=self.params.referee,
            note=note,
            stats=stats,
            monitor=self.monitor,
        )

    def _loop(self, net: sumolib.net.Net) -> tuple[str, dict[str, Any]]:
        """Drive ego from its insertion until it arrives or the episode ends; the note why it
        ended (empty when ego arrived) and the step counts."""
        sc = self.scenario
        stats: dict[str, Any] = {"stale": 0, "steps": 0}
        depart = wait_for_ego(sc.ego_id, sc.ego_depart + 60.0)
        if depart is None:
            return "ego was never inserted", stats
        drive = self._prepare(net, depart, stats)
        if self.pipeline is not None:
            live_from = self.pipeline.start(
                net=net,
                route=drive.route,
                ego=drive.ego,
                size=drive.size,
                stamp_base=self.stamp_base,
                health=self.health,
            )
            if live_from is None:
                return "the map service published no stop lines of this network", stats
            self.live_from = live_from
        while True:
            t = traci.simulation.getTime()
            note = self._ended(drive, t)
            if note is not None:
                return note, stats
            self._step(drive, t)

    def _prepare(self, net: sumolib.net.Net, depart: float, stats: dict[str, Any]) -> Drive:
        """Ego's speed mode, size and route, the referee's monitor and the seeded perception."""
        sc, p, ego = self.scenario, self.params, self.scenario.ego_id
        bp = p.bridge
        if self.policy != "sumo":
            traci.vehicle.setSpeedMode(ego, bp.speed_mode)
        size = ego_size(ego)
        route = lane_route(net, list(traci.vehicle.getRoute(ego)), traci.vehicle.getLaneID(ego))
        if self.trace is not None:
            self.trace.route_lanes = route.lanes
        monitor = monitor_for(net, route, p.referee, ego)
        rng = random.Random(f"noise:{sc.name}:{sc.episode_seed}")
        perception = Perception(self.noise, bp.fov_range, rng, bp.step_length)
        self.perception = perception
        return Drive(
            net=net,
            ego=ego,
            depart=depart,
            size=size,
            route=route,
            monitor=monitor,
            perception=perception,
            stats=stats,
            waited={},
        )

    def _ended(self, drive: Drive, t: float) -> str | None:
        """Why the episode ends at simulation time ``t`` [s] ("" when ego arrived); None: go on."""
        if drive.ego not in traci.vehicle.getIDList():
            return ""
        if t - drive.depart > self.params.bridge.max_episode_s:
            return "episode limit reached"
        if drive.collided_at is not None and t - drive.collided_at >= 1.0:
            return "stopped 1 s after a collision"
        return None

    def _step(self, drive: Drive, t: float) -> None:
        """One SUMO step: read ego, command the policy's speed, step, look for collisions and
        feed the referee."""
        ego = drive.ego
        stamp = self.stamp_base + WARMUP_LEAD + t
        drive.route, sample = read_ego(drive.net, ego, drive.route, drive.size[0])
        if self.trace is not None:
            self.trace.ego_xy.append((sample.x, sample.y))
        command = self._command(drive, sample, t, stamp)
        if command is not None:
            traci.vehicle.setSpeed(ego, command)
        traci.simulationStep()
        drive.stats["steps"] += 1
        for c in ego_collisions(ego):
            if drive.collided_at is None:
                drive.collided_at = traci.simulation.getTime()
                self.emit(
                    f"t={drive.collided_at:6.1f} s  COLLISION {c.collider} -> {c.victim} ({c.type})"
                )
        if watch(drive.monitor, drive.route, ego, self.trace):
            self.monitor = drive.monitor

    def _command(self, drive: Drive, sample: EgoSample, t: float, stamp: float) -> float | None:
        """The policy's speed command [m/s] for this step; None: SUMO drives ego."""
        if self.pipeline is not None:
            return self.pipeline.command(
                net=drive.net,
                route=drive.route,
                ego=drive.ego,
                sample=sample,
                size=drive.size,
                perception=drive.perception,
                t=t,
                stamp=stamp,
                stats=drive.stats,
            )
        if self.policy in BASELINES:
            return baseline_command(
                policy=self.policy,
                lane_id=sample.lane_id,
                s=sample.s,
                route=drive.route,
                waited=drive.waited,
                t=t,
                speed=sample.speed,
                params=self.params,
            )
        return None
