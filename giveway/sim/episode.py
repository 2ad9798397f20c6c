"""One episode in SUMO: ego driven by a policy, every other vehicle by SUMO, judged by the referee.

Policies: ``giveway`` (the real pipeline over Zenoh, through a :class:`PipelineLink`),
``never-yield``, ``always-stop`` (stop at the line, wait, go) and ``sumo`` (SUMO's own
junction model drives ego). All run on the same episodes and the same referee.
"""

import math
import random
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import libsumo as traci
import sumolib

from giveway.schemas.v1 import BehaviorState, Dimensions, EgoState, ObjectList, Pose, TrackedObject
from giveway.sim import referee
from giveway.sim.params import NoiseProfile, SimParams
from giveway.sim.pipeline import PipelineLink
from giveway.sim.route import LaneRoute, ego_route_message, lane_route
from giveway.sim.scenarios import Scenario

WARMUP_LEAD = 60.0  # [s] pipeline time reserved before ego's departure for the warm-up frames
WARMUP_FRAMES = 20  # clean lockstep frames after the pipeline is up: 2 s, above every hold time
# [s] pipeline-time jump before those frames, above the decider's and the FSM's restart_gap
# (5 s): both restart there, so however many frames the pipeline took to come up, the
# episode starts from the same state
WARMUP_RESTART_GAP = 10.0
POLICIES = ("giveway", "never-yield", "always-stop", "sumo")
STOPPING_STATES = frozenset(
    {
        "YieldStop",
        "YieldWait",
        "StopLineStop",
        "StopLineWait",
        "TrafficLightStop",
        "TrafficLightWait",
        "EmergencyStop",
    }
)
CLASSES = {
    "passenger": "car",
    "delivery": "truck",
    "truck": "truck",
    "trailer": "truck",
    "bus": "bus",
    "coach": "bus",
    "motorcycle": "motorcycle",
    "moped": "motorcycle",
    "bicycle": "bicycle",
    "pedestrian": "pedestrian",
}

Event = Callable[[str], None]


@dataclass
class Trace:
    """What the bird's-eye plot needs: ego's track, the others' tracks, where ego yielded."""

    ego_xy: list[tuple[float, float]] = field(default_factory=list)
    yield_points: list[tuple[float, float, str]] = field(default_factory=list)
    others: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    route_lanes: list[str] = field(default_factory=list)


@dataclass
class Result:
    policy: str
    scenario: str
    episode_seed: int
    success: bool
    collision: bool
    collision_events: int
    conflicts: int
    min_ttc: float | None
    max_drac: float | None
    min_pet: float | None
    disturbances: int
    deadlock: bool
    unnecessary_stops: int
    time_through_s: float | None
    stale_steps: int
    steps: int
    ego_depart: float
    density: float | None
    note: str = ""
    disturbed: list[str] = field(
        default_factory=list
    )  # "vehicle@time:accel (speed, leader and gap)" of each disturbed priority vehicle

    def verdict(self) -> dict[str, Any]:
        return asdict(self)


def sumo_files(outdir: Path, policy: str, scenario: Scenario) -> dict[str, Path]:
    stem = f"{policy}_{scenario.name}-{scenario.episode_seed}"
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


class Perception:
    """SUMO's ground truth as an ObjectList: centres from front bumpers, seeded noise, latency."""

    def __init__(self, noise: NoiseProfile, fov: float, rng: random.Random, step: float) -> None:
        self.noise = noise
        self.fov = noise.range or fov
        self.rng = rng
        self.delay_steps = round(noise.latency / step)
        self.ids: dict[str, int] = {}
        self.queue: deque[ObjectList] = deque()
        self._types: dict[str, tuple[float, float, float, str]] = {}

    def track_id(self, vid: str) -> int:
        if vid not in self.ids:
            self.ids[vid] = len(self.ids) + 1
        return self.ids[vid]

    def vtype(self, type_id: str) -> tuple[float, float, float, str]:
        if type_id not in self._types:
            vt = traci.vehicletype
            self._types[type_id] = (
                vt.getLength(type_id),
                vt.getWidth(type_id),
                vt.getHeight(type_id),
                CLASSES.get(vt.getVehicleClass(type_id), "unknown"),
            )
        return self._types[type_id]

    def observe(self, stamp: float, ego: str, ego_xy: tuple[float, float]) -> ObjectList | None:
        n = self.noise
        objs = []
        for vid in traci.vehicle.getIDList():
            if vid == ego:
                continue
            length, width, height, cls = self.vtype(traci.vehicle.getTypeID(vid))
            x, y, yaw = center_pose(
                traci.vehicle.getPosition(vid), traci.vehicle.getAngle(vid), length
            )
            if math.hypot(x - ego_xy[0], y - ego_xy[1]) > self.fov:
                continue
            tid = self.track_id(vid)
            if n.miss_probability and self.rng.random() < n.miss_probability:
                continue
            v = traci.vehicle.getSpeed(vid)
            if n.position_sigma:
                x += self.rng.gauss(0.0, n.position_sigma)
                y += self.rng.gauss(0.0, n.position_sigma)
            if n.heading_sigma:
                yaw += self.rng.gauss(0.0, n.heading_sigma)
            if n.speed_sigma:
                v = max(0.0, v + self.rng.gauss(0.0, n.speed_sigma))
            signal = None
            if not (n.signal_miss_probability and self.rng.random() < n.signal_miss_probability):
                signal = turn_signal(traci.vehicle.getSignals(vid))
            objs.append(
                TrackedObject(
                    track_id=tid,
                    x=x,
                    y=y,
                    yaw=math.remainder(yaw, math.tau),
                    v=min(v, 99.0),
                    width=min(width, 5.0),
                    length=min(length, 30.0),
                    height=min(height, 6.0),
                    object_class=cls,
                    turn_signal=signal,
                )
            )
        self.queue.append(ObjectList(stamp=stamp, objects=objs))
        if len(self.queue) > self.delay_steps:
            return self.queue.popleft()
        return None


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


def speed_command(state: BehaviorState, stop_decel: float) -> float:
    """Target speed, capped in the stopping states so ego stops by the stop point.

    ``stop_distance`` is from ego's front bumper (the decider measures the line from it and
    the FSM already keeps its margin), so nothing is added here.
    """
    v = state.target_speed
    if state.state == "EmergencyStop":
        return 0.0
    if state.state in STOPPING_STATES and state.stop_distance is not None:
        v = min(v, math.sqrt(2.0 * stop_decel * max(0.0, state.stop_distance)))
    return v


def baseline_speed(
    policy: str,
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


class Episode:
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
        self.answer_wall: list[
            float
        ] = []  # [s] wall time per lockstep round trip (not in the verdict)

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
        return self._judge(note, stats)

    def _loop(self, net: sumolib.net.Net) -> tuple[str, dict[str, Any]]:
        sc, p, ego = self.scenario, self.params, self.scenario.ego_id
        bp = p.bridge
        stats: dict[str, Any] = {"stale": 0, "steps": 0}
        while ego not in traci.vehicle.getIDList():
            if traci.simulation.getTime() > sc.ego_depart + 60.0:
                return "ego was never inserted", stats
            traci.simulationStep()
        depart = traci.simulation.getTime()
        if self.policy != "sumo":
            traci.vehicle.setSpeedMode(ego, bp.speed_mode)
        ego_type = traci.vehicle.getTypeID(ego)
        length, width = traci.vehicletype.getLength(ego_type), traci.vehicletype.getWidth(ego_type)
        height = traci.vehicletype.getHeight(ego_type)
        route = lane_route(net, list(traci.vehicle.getRoute(ego)), traci.vehicle.getLaneID(ego))
        if self.trace is not None:
            self.trace.route_lanes = route.lanes
        monitor = referee.Monitor(
            p.referee,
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
        rng = random.Random(f"noise:{sc.name}:{sc.episode_seed}")
        perception = Perception(self.noise, bp.fov_range, rng, bp.step_length)
        self.perception = perception
        waited: dict[str, float] = {}
        link = self.link if self.policy == "giveway" else None
        last_state: str | None = None
        route_sent: list[str] | None = None
        if link is not None:
            lanes = {ln.getID() for e in net.getEdges(withInternal=True) for ln in e.getLanes()}
            if not link.wait_map(lanes, bp.startup_timeout):
                return "the map service published no stop lines of this network", stats
            front = traci.vehicle.getPosition(ego)
            x0, y0, yaw0 = center_pose(front, traci.vehicle.getAngle(ego), length)
            start = EgoState(
                stamp=self.stamp_base + WARMUP_LEAD + traci.simulation.getTime(),
                pose=Pose(x=x0, y=y0, yaw=math.remainder(yaw0, math.tau)),
                speed=traci.vehicle.getSpeed(ego),
                dimensions=Dimensions(length=length, width=width, height=height),
            )
            link.publish_route(ego_route_message(net, route, start.stamp - WARMUP_LEAD))
            route_sent = list(route.lanes)
            self._warm_up(link, start)
            self.live_from = start.stamp
        collided_at: float | None = None
        tick = time.monotonic()
        while True:
            t = traci.simulation.getTime()
            arrived = ego not in traci.vehicle.getIDList()
            if arrived:
                return "", stats
            if t - depart > bp.max_episode_s:
                return "episode limit reached", stats
            if collided_at is not None and t - collided_at >= 1.0:
                return "stopped 1 s after a collision", stats
            stamp = self.stamp_base + WARMUP_LEAD + t
            lane_id = traci.vehicle.getLaneID(ego)
            if lane_id not in route.offsets and not lane_id.startswith(":"):
                route = lane_route(
                    net,
                    list(traci.vehicle.getRoute(ego))[traci.vehicle.getRouteIndex(ego) :],
                    lane_id,
                )
            s = route.position(lane_id, traci.vehicle.getLanePosition(ego))
            speed = traci.vehicle.getSpeed(ego)
            x, y, yaw = center_pose(
                traci.vehicle.getPosition(ego), traci.vehicle.getAngle(ego), length
            )
            if self.trace is not None:
                self.trace.ego_xy.append((x, y))
            command: float | None = None
            if link is not None:
                if route.lanes != route_sent:
                    link.publish_route(ego_route_message(net, route, stamp))
                    route_sent = list(route.lanes)
                ego_state = EgoState(
                    stamp=stamp,
                    pose=Pose(x=x, y=y, yaw=math.remainder(yaw, math.tau)),
                    speed=speed,
                    acceleration=max(-30.0, min(30.0, traci.vehicle.getAcceleration(ego))),
                    dimensions=Dimensions(length=length, width=width, height=height),
                )
                link.publish_state(ego_state)
                objects = perception.observe(stamp, ego, (x, y))
                answer: BehaviorState | None = None
                if self.clock == "lockstep":
                    if objects is not None:
                        seq = link.publish_objects(objects)
                        asked = time.monotonic()
                        answer = link.wait_answer(seq, bp.lockstep_timeout)
                        self.answer_wall.append(time.monotonic() - asked)
                    else:
                        answer = link.latest
                else:
                    if objects is not None:
                        link.publish_objects(objects)
                    tick += bp.step_length
                    time.sleep(max(0.0, tick - time.monotonic()))
                    if (
                        link.latest is not None
                        and time.monotonic() - link.latest_at <= bp.lockstep_timeout
                    ):
                        answer = link.latest
                if answer is None:
                    stats["stale"] += 1
                    command = max(0.0, speed - bp.stale_brake_decel * bp.step_length)
                    if stats["stale"] == 1 or stats["stale"] % 50 == 0:
                        self.emit(
                            f"t={t:6.1f} s  stale input: no answer from the pipeline "
                            f"({stats['stale']} steps), braking"
                        )
                        if self.clock == "lockstep" and objects is not None:
                            link.node.log.warning(
                                "stale_step", t=round(t, 1), stamp=stamp, hops=link.hop_report(seq)
                            )
                else:
                    # the controller keeps the lane's limit, which no v1 stream carries to the FSM
                    command = min(
                        speed_command(answer, bp.stop_decel), traci.lane.getMaxSpeed(lane_id)
                    )
                    if answer.state != last_state:
                        self.emit(
                            f"t={t:6.1f} s  FSM {last_state or '-'} -> {answer.state}: "
                            f"{answer.reason}"
                        )
                        if answer.state in ("YieldStop", "YieldWait") and self.trace is not None:
                            self.trace.yield_points.append((x, y, answer.state))
                        last_state = answer.state
            elif self.policy in ("never-yield", "always-stop"):
                limit = traci.lane.getMaxSpeed(lane_id)
                command = baseline_speed(
                    self.policy,
                    s if s is not None else 0.0,
                    limit,
                    route,
                    waited,
                    t,
                    0.0,
                    p.baselines.comfort_decel,
                    p.baselines.always_stop_wait,
                    p.referee.stopped_speed,
                    speed,
                )
            if command is not None:
                traci.vehicle.setSpeed(ego, command)
            traci.simulationStep()
            stats["steps"] += 1
            for c in traci.simulation.getCollisions():
                if ego in (c.collider, c.victim) and collided_at is None:
                    collided_at = traci.simulation.getTime()
                    self.emit(
                        f"t={collided_at:6.1f} s  COLLISION {c.collider} -> {c.victim} ({c.type})"
                    )
            self._watch(monitor, route, ego)

    def _warm_up(self, link: PipelineLink, start: EgoState) -> None:
        """Bring the pipeline to the same state before every episode, however fast it came up.

        Samples put before Zenoh has routed the services' subscriptions are lost, and services
        that have not seen every input yet answer fail-safe; both depend on start-up timing.
        So ego's departure pose (with an empty ObjectList) is published at 10 Hz of pipeline
        time, up to ``WARMUP_LEAD`` before the departure, until an answer comes back whose
        decision is not fail-safe; then, after a jump of ``WARMUP_RESTART_GAP`` in pipeline
        time that restarts the decider and the FSM (how many frames came before must not
        show, e.g. in the phase of the FSM's speed ramp), ``WARMUP_FRAMES`` lockstep frames
        end just before the departure, so every hold timer has run out and the episode starts
        from a settled state.
        A dead service ends the wait at once; no answer within ``startup_timeout`` is an error.
        """
        bp = self.params.bridge
        t0 = start.stamp

        def frame(stamp: float) -> int:
            link.publish_state(start.model_copy(update={"stamp": stamp}))
            return link.publish_objects(ObjectList(stamp=stamp, objects=[]))

        deadline = time.monotonic() + bp.startup_timeout
        first = t0 - WARMUP_LEAD
        k, answered = 0, 0
        while True:
            if time.monotonic() > deadline:
                raise RuntimeError(
                    f"the pipeline gave no usable answer within {bp.startup_timeout} s"
                )
            dead = self.health()
            if dead:
                raise RuntimeError(f"pipeline processes died: {', '.join(dead)}")
            stamp = first + 0.1 * k
            if stamp >= t0 - 0.1 * (WARMUP_FRAMES + 1) - WARMUP_RESTART_GAP:
                raise RuntimeError("the pipeline answered only fail-safe during the whole warm-up")
            sent = time.monotonic()
            answer = link.wait_answer(frame(stamp), 0.2)
            k += 1
            # 10 Hz of wall time too, so a service still loading the map has the time to finish
            time.sleep(max(0.0, 0.1 - (time.monotonic() - sent)))
            if answer is None or answer.source_seq is None:
                continue
            answered += 1
            if (
                answered >= 2
                and link.decision_kinds.get(answer.source_seq, "fail_safe") != "fail_safe"
            ):
                break
        for j in range(WARMUP_FRAMES, 0, -1):
            if link.wait_answer(frame(t0 - 0.1 * j), bp.lockstep_timeout) is None:
                raise RuntimeError("the pipeline stopped answering during the warm-up")

    def _watch(self, monitor: referee.Monitor, route: LaneRoute, ego: str) -> None:
        ids = traci.vehicle.getIDList()
        if ego not in ids:
            return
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
            if self.trace is not None:
                x, y = traci.vehicle.getPosition(vid)
                self.trace.others.setdefault(vid, []).append((x, y))
        monitor.update(t, s, traci.vehicle.getSpeed(ego), bool(leader and leader[0]), others)
        self._monitor = monitor

    def _judge(self, note: str, stats: dict[str, Any]) -> Result:
        p, sc = self.params.referee, self.scenario
        collisions = referee.read_collisions(self.files["collision"], sc.ego_id)
        conflicts = referee.read_ssm(self.files["ssm"])
        bad = referee.serious(conflicts, p)
        trip = referee.read_trip(self.files["tripinfo"], sc.ego_id)
        arrived = trip is not None and trip["arrival"] >= 0
        through = trip["duration"] if arrived else None
        deadlock = not collisions and (
            not arrived or (through is not None and through > p.deadlock_s)
        )
        monitor: referee.Monitor | None = getattr(self, "_monitor", None)
        disturbances = len(monitor.disturbed) if monitor else 0
        unnecessary = len(monitor.unnecessary_stops) if monitor else 0
        ttcs = [c.min_ttc for c in conflicts if c.min_ttc is not None]
        dracs = [c.max_drac for c in conflicts if c.max_drac is not None]
        pets = [c.pet for c in conflicts if c.pet is not None]
        success = not collisions and not bad and disturbances == 0 and not deadlock
        return Result(
            self.policy,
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
