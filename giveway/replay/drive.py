"""One ego track driven through the real services in lockstep (the imperative shell).

Every 0.1 s of the recording: ego's state (``pipeline``: where the longitudinal model has
taken it under the FSM's commands; ``log``: its recorded state) and every other recorded
vehicle as an ObjectList go out; the FSM's answer to that ObjectList comes back. ``never-
yield`` drives the route at the lanes' speed limits without the pipeline.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from giveway.replay.case import EgoCase
from giveway.replay.longitudinal import Limits, Motion, step
from giveway.replay.perception import RecordedPerception
from giveway.replay.route_path import route_message
from giveway.replay.tracks import Recording, Track
from giveway.schemas.v1 import Dimensions, EgoState, MapLanes, ObjectList, Pose
from giveway.sim.params import BridgeParams, NoiseProfile
from giveway.sim.pipeline import PipelineLink
from giveway.sim.pipeline_policy import speed_command
from giveway.sim.warmup import WARMUP_LEAD, warm_up


@dataclass
class Drive:
    """What ego did, step by step; ``decisions`` the decider's kind per step (None: no answer)."""

    t: list[float] = field(default_factory=list)
    s: list[float] = field(default_factory=list)
    v: list[float] = field(default_factory=list)
    states: list[str | None] = field(default_factory=list)
    decisions: list[str | None] = field(default_factory=list)
    stale: int = 0

    def track(self, case: EgoCase) -> Track:
        """The drive as a track of the recording (ego's pose on its route's centreline)."""
        poses = np.array([case.line.pose_at(s) for s in self.s])
        v = np.array(self.v)
        t = np.array(self.t)
        src = case.track
        return Track(
            track_id=src.track_id, object_class=src.object_class, length=src.length, width=src.width,
            t=t, x=poses[:, 0], y=poses[:, 1], vx=v * np.cos(poses[:, 2]), vy=v * np.sin(poses[:, 2]),
            yaw=poses[:, 2], frames=np.rint(t / 0.1).astype(np.int64),
        )


@dataclass(frozen=True)
class Setting:
    policy: str  # giveway | never-yield
    mode: str  # pipeline | log
    limits: Limits
    max_speed: float  # [m/s] ego's cruise cap
    bridge: BridgeParams
    dt: float  # [s]
    until: float  # [s] recording time the drive ends at the latest
    noise: NoiseProfile | None = None  # the others through this perception noise (None: as recorded)


def run(case: EgoCase, recording: Recording, lanes: MapLanes, setting: Setting, *,
        link: PipelineLink | None, stamp_base: float, health,
        perception: RecordedPerception | None = None) -> Drive:
    """Drive ``case`` from its first recorded state until through, or ``setting.until``;
    ``perception``: the others through a noise profile (None: as recorded)."""
    track, dt = case.track, setting.dt
    t0 = float(track.t[0])
    speeds = {ln.id: ln.speed_limit for ln in lanes.lanes}
    dims = Dimensions(length=track.length, width=track.width)
    motion = Motion(s=case.s0, v=float(math.hypot(track.vx[0], track.vy[0])))
    if link is not None:
        start = _ego_state(case, motion, stamp_base + WARMUP_LEAD + t0, dims)
        link.publish_route(route_message(lanes, case.route, start.stamp - WARMUP_LEAD))
        warm_up(link, start, bridge=setting.bridge, health=health)
    drive = Drive()
    limit = min(setting.until, t0 + case.human_time + 120.0)
    t = t0
    while t <= limit + 1e-9:
        if setting.mode == "log":
            recorded = track.state_at(t)
            if recorded is None:
                break
            motion = Motion(s=case.line.project(recorded.x, recorded.y)[0], v=recorded.v)
        state = _ego_state(case, motion, stamp_base + WARMUP_LEAD + t, dims)
        answer, kind = None, None
        if link is not None:
            link.publish_state(state)
            answer, kind = _ask(link, _objects(recording, track, t, state, perception), setting)
        cap = min(setting.max_speed, speeds.get(case.lane_at(motion.s), setting.max_speed))
        if link is None:
            command = cap
        elif answer is None:
            drive.stale += 1
            command = max(0.0, motion.v - setting.bridge.stale_brake_decel * dt)
        else:
            command = min(cap, speed_command(answer, setting.bridge.stop_decel))
        drive.t.append(round(t, 6))
        drive.s.append(motion.s)
        drive.v.append(motion.v)
        drive.states.append(None if answer is None else answer.state)
        drive.decisions.append(kind)
        if setting.mode == "pipeline":
            if motion.s >= case.end:
                break
            motion = step(motion, command, dt, setting.limits)
        t = round(t + dt, 6)
    return drive


def _objects(recording: Recording, track: Track, t: float, state: EgoState,
             perception: RecordedPerception | None) -> ObjectList | None:
    """This step's ObjectList: the others as recorded, or as perceived (None: nothing due yet)."""
    others = recording.objects_at(t, exclude=[track.track_id])
    if perception is None:
        return ObjectList(stamp=state.stamp, objects=others)
    return perception.observe(state.stamp, others, (state.pose.x, state.pose.y))


def _ask(link: PipelineLink, objects: ObjectList | None, setting: Setting):
    """The FSM's answer to ``objects`` and the decision's kind; with no ObjectList due this
    step (perception latency), the latest answer, as the closed loop's bridge does."""
    if objects is None:
        return link.latest, None
    seq = link.publish_objects(objects)
    answer = link.wait_answer(seq, setting.bridge.lockstep_timeout)
    kind = None if answer is None else link.decision_kind(seq, setting.bridge.lockstep_timeout)
    return answer, kind


def _ego_state(case: EgoCase, motion: Motion, stamp: float, dims: Dimensions) -> EgoState:
    x, y, yaw = case.line.pose_at(motion.s)
    return EgoState(stamp=stamp, pose=Pose(x=x, y=y, yaw=yaw), speed=motion.v, dimensions=dims)
