"""The ``giveway`` policy: ego driven by the real pipeline over Zenoh. Each step publishes
ego's state, its route when it changes and perception's objects, takes the FSM's answer
(in lockstep: the answer to this step's objects; in real time: the latest fresh one) and
turns it into a speed command; without an answer ego brakes."""

import math
import time
from collections.abc import Callable

import libsumo as traci
import sumolib

from giveway.schemas.v1 import BehaviorState, Dimensions, EgoState, ObjectList, Pose
from giveway.sim.params import BridgeParams
from giveway.sim.perception import Perception
from giveway.sim.pipeline import PipelineLink
from giveway.sim.results import Trace
from giveway.sim.route import LaneRoute, ego_route_message
from giveway.sim.sumo_io import EgoSample, center_pose
from giveway.sim.warmup import WARMUP_LEAD, warm_up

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


class PipelinePolicy:
    """One episode's side of the bus: its warm-up, then a speed command per step."""

    def __init__(
        self,
        link: PipelineLink,
        *,
        clock: str,
        bridge: BridgeParams,
        emit: Callable[[str], None],
        trace: Trace | None,
        answer_wall: list[float],
    ) -> None:
        self.link, self.clock, self.bp = link, clock, bridge
        self.emit, self.trace = emit, trace
        self.answer_wall = answer_wall  # [s] wall time per lockstep round trip, appended to
        self.last_state: str | None = None
        self.route_sent: list[str] | None = None
        self.tick = 0.0  # [s] monotonic time the last real-time step was due

    def start(
        self,
        *,
        net: sumolib.net.Net,
        route: LaneRoute,
        ego: str,
        size: tuple[float, float, float],
        stamp_base: float,
        health: Callable[[], list[str]],
    ) -> float | None:
        """Wait for the map, publish ego's route and warm the pipeline up at ego's departure
        pose; the first pipeline stamp of the episode, or None when the map service published
        no stop lines of this network."""
        link, bp = self.link, self.bp
        length, width, height = size
        lanes = {ln.getID() for e in net.getEdges(withInternal=True) for ln in e.getLanes()}
        if not link.wait_map(lanes, bp.startup_timeout):
            return None
        front = traci.vehicle.getPosition(ego)
        x0, y0, yaw0 = center_pose(front, traci.vehicle.getAngle(ego), length)
        start = EgoState(
            stamp=stamp_base + WARMUP_LEAD + traci.simulation.getTime(),
            pose=Pose(x=x0, y=y0, yaw=math.remainder(yaw0, math.tau)),
            speed=traci.vehicle.getSpeed(ego),
            dimensions=Dimensions(length=length, width=width, height=height),
        )
        link.publish_route(ego_route_message(net, route, start.stamp - WARMUP_LEAD))
        self.route_sent = list(route.lanes)
        warm_up(link, start, bridge=bp, health=health)
        self.tick = time.monotonic()
        return start.stamp

    def command(
        self,
        *,
        net: sumolib.net.Net,
        route: LaneRoute,
        ego: str,
        sample: EgoSample,
        size: tuple[float, float, float],
        perception: Perception,
        t: float,
        stamp: float,
        stats: dict[str, int],
    ) -> float:
        """Publish this step's inputs and turn the answer into ego's speed command [m/s]."""
        link = self.link
        length, width, height = size
        if route.lanes != self.route_sent:
            link.publish_route(ego_route_message(net, route, stamp))
            self.route_sent = list(route.lanes)
        ego_state = EgoState(
            stamp=stamp,
            pose=Pose(x=sample.x, y=sample.y, yaw=math.remainder(sample.yaw, math.tau)),
            speed=sample.speed,
            acceleration=max(-30.0, min(30.0, traci.vehicle.getAcceleration(ego))),
            dimensions=Dimensions(length=length, width=width, height=height),
        )
        link.publish_state(ego_state)
        objects = perception.observe(stamp, ego, (sample.x, sample.y))
        answer, seq = self._answer(objects)
        if answer is None:
            return self._stale(sample=sample, t=t, stamp=stamp, stats=stats, seq=seq)
        return self._follow(answer, sample=sample, t=t)

    def _answer(self, objects: ObjectList | None) -> tuple[BehaviorState | None, int | None]:
        """The FSM's answer of this step and the sequence number its objects went out with."""
        link, bp = self.link, self.bp
        answer: BehaviorState | None = None
        seq: int | None = None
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
            self.tick += bp.step_length
            time.sleep(max(0.0, self.tick - time.monotonic()))
            if link.latest is not None and time.monotonic() - link.latest_at <= bp.lockstep_timeout:
                answer = link.latest
        return answer, seq

    def _stale(
        self,
        *,
        sample: EgoSample,
        t: float,
        stamp: float,
        stats: dict[str, int],
        seq: int | None,
    ) -> float:
        """No answer this step: count it, say so now and then, brake."""
        bp = self.bp
        stats["stale"] += 1
        command = max(0.0, sample.speed - bp.stale_brake_decel * bp.step_length)
        if stats["stale"] == 1 or stats["stale"] % 50 == 0:
            self.emit(
                f"t={t:6.1f} s  stale input: no answer from the pipeline "
                f"({stats['stale']} steps), braking"
            )
            if seq is not None:  # lockstep, and this step's objects went out as ``seq``
                self.link.node.log.warning(
                    "stale_step", t=round(t, 1), stamp=stamp, hops=self.link.hop_report(seq)
                )
        return command

    def _follow(self, answer: BehaviorState, *, sample: EgoSample, t: float) -> float:
        """The answer's speed command; a change of the FSM's state is told and traced."""
        # the controller keeps the lane's limit, which no v1 stream carries to the FSM
        command = min(
            speed_command(answer, self.bp.stop_decel), traci.lane.getMaxSpeed(sample.lane_id)
        )
        if answer.state != self.last_state:
            self.emit(
                f"t={t:6.1f} s  FSM {self.last_state or '-'} -> {answer.state}: "
                f"{answer.reason}"
            )
            if answer.state in ("YieldStop", "YieldWait") and self.trace is not None:
                self.trace.yield_points.append((sample.x, sample.y, answer.state))
            self.last_state = answer.state
        return command
