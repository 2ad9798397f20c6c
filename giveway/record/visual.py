"""Foxglove's view of the streams (pure: giveway messages in, encoded Foxglove messages out).

Channels, all under ``/giveway/<vehicle>/viz/``, written beside the wire channels by the
recorder (``--foxglove``, on by default):

- ``map`` (``foxglove.SceneUpdate``, protobuf; from map/lanes, map/stop_lines): lane
  centrelines (junction lanes darker), stop lines red across their lane;
- ``ego`` (SceneUpdate; ego/state): ego's box, green;
- ``objects`` (SceneUpdate; perception/objects): every object's box, blue, with its track id;
- ``predictions`` (SceneUpdate; prediction/objects v3, or v2 where a recording has it): each
  mode's trajectory as a line, red (likely) to blue (unlikely), modes below 5 % left out;
- ``decision`` (SceneUpdate; decision/yield): the decision's stop line coloured by kind
  (yield red, clear green, committed orange, fail-safe grey) with its text;
- ``log`` (``foxglove.Log``; decision/yield, behavior/state): a line per change of decision
  (kind, agents yielded to) or of FSM state, with the reason;
- ``plot`` (``giveway.viz.Plot``, json; behavior/state): ego speed, target speed, state
  (name and code), decision (and code), minimum TTC and its agent, per behaviour state.

Entity times are the message's receipt time (the recording's log time, the viewer's clock);
the pipeline stamp is in each entity's metadata and in the plot channel.
"""

import functools
import json
import math
from dataclasses import dataclass
from typing import Any

import foxglove.messages as fx

from giveway.schemas import v2, v3
from giveway.schemas.v1 import BehaviorState, EgoState, MapLanes, ObjectList, StopLines, YieldDecision

STATES = ("Forward", "Follow", "StopLineStop", "StopLineWait", "YieldStop", "YieldWait",
          "TrafficLightStop", "TrafficLightWait", "EmergencyStop")
DECISIONS = ("no_yield_area", "clear", "yield", "committed", "fail_safe")
KIND_COLOURS = {"yield": (0.9, 0.1, 0.1), "clear": (0.1, 0.8, 0.2), "committed": (1.0, 0.6, 0.0),
                "fail_safe": (0.5, 0.5, 0.5), "no_yield_area": (0.3, 0.3, 0.3)}
MIN_PROBABILITY = 0.05  # modes less likely than this are not drawn
MAX_POINTS = 12  # points per drawn trajectory (evenly picked)
LIFETIME_NS = 300_000_000  # [ns] boxes and lines vanish when not renewed (three steps)
STOP_LINE_HALF_WIDTH = 2.0  # [m]

PLOT_SCHEMA: dict[str, Any] = {
    "title": "giveway.viz.Plot",
    "type": "object",
    "properties": {
        "stamp": {"type": "number", "description": "[s] pipeline time of the behaviour state"},
        "ego_speed": {"type": ["number", "null"], "description": "[m/s] ego's latest EgoState"},
        "target_speed": {"type": "number", "description": "[m/s] the FSM's"},
        "state": {"type": "string", "enum": list(STATES)},
        "state_code": {"type": "integer", "description": "index in " + ", ".join(STATES)},
        "decision": {"type": ["string", "null"], "enum": [*DECISIONS, None]},
        "decision_code": {"type": ["integer", "null"], "description": "index in " + ", ".join(DECISIONS)},
        "min_ttc": {"type": ["number", "null"], "description": "[s] smallest TTC among the decision's agents"},
        "min_ttc_agent": {"type": ["integer", "null"]},
    },
    "required": ["stamp", "target_speed", "state", "state_code"],
    "additionalProperties": False,
}


@dataclass(frozen=True)
class Visual:
    topic: str  # below /giveway/<vehicle>/viz/
    schema: str  # foxglove.SceneUpdate, foxglove.Log, giveway.viz.Plot
    data: bytes


def _time(ns: int) -> fx.Timestamp:
    return fx.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _pose(x: float, y: float, yaw: float, z: float = 0.0) -> fx.Pose:
    return fx.Pose(position=fx.Vector3(x=x, y=y, z=z),
                   orientation=fx.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))


def _colour(rgb: tuple[float, float, float], a: float = 1.0) -> fx.Color:
    return fx.Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)


def _line(points: list[tuple[float, float]], rgb: tuple[float, float, float], width: float, a: float = 1.0):
    return fx.LinePrimitive(type=fx.LinePrimitiveLineType.LineStrip, pose=_pose(0.0, 0.0, 0.0), thickness=width,
                            scale_invariant=False, points=[fx.Point3(x=x, y=y, z=0.0) for x, y in points],
                            color=_colour(rgb, a))


def _text(x: float, y: float, text: str, rgb=(1.0, 1.0, 1.0)) -> fx.TextPrimitive:
    return fx.TextPrimitive(pose=_pose(x, y, 0.0, 2.0), billboard=True, font_size=14.0, scale_invariant=True,
                            color=_colour(rgb), text=text)


def _entity(ns: int, eid: str, stamp: float, *, lifetime: int = LIFETIME_NS, **primitives) -> fx.SceneEntity:
    return fx.SceneEntity(timestamp=_time(ns), frame_id="map", id=eid, lifetime=fx.Duration(sec=0, nsec=lifetime),
                          frame_locked=False, metadata=[fx.KeyValuePair(key="stamp", value=f"{stamp:.3f}")],
                          **primitives)


def _update(entities: list[fx.SceneEntity], ns: int, *, replace: bool) -> bytes:
    deletions = [fx.SceneEntityDeletion(timestamp=_time(ns), type=fx.SceneEntityDeletionType.All, id="")]
    return fx.SceneUpdate(deletions=deletions if replace else [], entities=entities).encode()


def _box(x: float, y: float, yaw: float, length: float, width: float, height: float, rgb) -> fx.CubePrimitive:
    return fx.CubePrimitive(pose=_pose(x, y, yaw, height / 2), size=fx.Vector3(x=length, y=width, z=height),
                            color=_colour(rgb, 0.8))


def stop_line_ends(x: float, y: float, yaw: float) -> list[tuple[float, float]]:
    """The two ends of a stop line drawn across its lane at pose (x, y, yaw)."""
    dx, dy = -math.sin(yaw) * STOP_LINE_HALF_WIDTH, math.cos(yaw) * STOP_LINE_HALF_WIDTH
    return [(x - dx, y - dy), (x + dx, y + dy)]


@functools.lru_cache(maxsize=256)
def pick(n: int, most: int = MAX_POINTS) -> list[int]:
    """At most ``most`` indices of ``n`` points, evenly spread, the first and last kept."""
    if n <= most:
        return list(range(n))
    return sorted({round(i * (n - 1) / (most - 1)) for i in range(most)})


def map_scene(lanes: MapLanes | None, stops: StopLines | None, ns: int) -> bytes:
    """Lanes and stop lines, kept until the next map (no lifetime)."""
    entities = []
    for lane in lanes.lanes if lanes else []:
        rgb = (0.55, 0.55, 0.55) if lane.is_junction else (0.8, 0.8, 0.8)
        entities.append(_entity(ns, f"lane/{lane.id}", 0.0, lifetime=0,
                                lines=[_line([(w[0], w[1]) for w in lane.waypoints], rgb, 0.15)]))
    for s in stops.stop_lines if stops else []:
        entities.append(_entity(ns, f"stop/{s.id}", 0.0, lifetime=0,
                                lines=[_line(stop_line_ends(s.pose.x, s.pose.y, s.pose.yaw), (0.9, 0.1, 0.1), 0.4)]))
    return _update(entities, ns, replace=True)


def ego_scene(ego: EgoState, ns: int) -> bytes:
    d = ego.dimensions
    box = _box(ego.pose.x, ego.pose.y, ego.pose.yaw, d.length, d.width, d.height, (0.1, 0.8, 0.2))
    return _update([_entity(ns, "ego", ego.stamp, cubes=[box])], ns, replace=False)


def objects_scene(objects: ObjectList, ns: int) -> bytes:
    entities = [
        _entity(ns, f"object/{o.track_id}", objects.stamp,
                cubes=[_box(o.x, o.y, o.yaw, o.length, o.width, o.height, (0.2, 0.4, 1.0))],
                texts=[_text(o.x, o.y, str(o.track_id))])
        for o in objects.objects
    ]
    return _update(entities, ns, replace=True)


def predictions_scene(predicted: v2.PredictedObjects | v3.PredictedObjects, ns: int) -> bytes:
    lines = []
    for p in predicted.objects:
        for mode in p.modes:
            if mode.probability < MIN_PROBABILITY:
                continue
            points = mode.trajectory
            xy = points[pick(len(points)), 1:3].tolist()
            rgb = (mode.probability, 0.2, 1.0 - mode.probability)
            lines.append(_line(xy, rgb, 0.25, a=0.5 + 0.5 * mode.probability))
    return _update([_entity(ns, "predictions", predicted.stamp, lines=lines)], ns, replace=True)


def decision_scene(decision: YieldDecision, stops: StopLines | None, ns: int) -> bytes:
    d = decision.decision
    stop = next((s for s in (stops.stop_lines if stops else []) if s.id == getattr(d, "stop_line", None)), None)
    if stop is None:
        return _update([], ns, replace=True)
    rgb = KIND_COLOURS[d.kind]
    line = _line(stop_line_ends(stop.pose.x, stop.pose.y, stop.pose.yaw), rgb, 0.8)
    text = _text(stop.pose.x, stop.pose.y, decision_text(decision), rgb)
    return _update([_entity(ns, "decision", decision.stamp, lines=[line], texts=[text])], ns, replace=True)


def min_ttc(decision: YieldDecision | None) -> tuple[float | None, int | None]:
    """The smallest TTC [s] among a decision's agents and whose it is."""
    agents = [a for a in (decision.decision.agents if decision else []) if a.ttc is not None]
    if not agents:
        return None, None
    best = min(agents, key=lambda a: a.ttc)
    return best.ttc, best.track_id


def decision_text(decision: YieldDecision) -> str:
    d = decision.decision
    if d.kind == "yield":
        ttc = f", min TTC {d.min_ttc:.2f} s" if d.min_ttc is not None else ""
        return f"yield to {d.yield_to}{ttc}"
    if d.kind == "fail_safe":
        return f"fail_safe: {d.reason}"
    return d.kind


def log_line(ns: int, name: str, level: fx.LogLevel, message: str) -> bytes:
    return fx.Log(timestamp=_time(ns), level=level, message=message, name=name, file="", line=0).encode()


def plot_row(state: BehaviorState, ego: EgoState | None, decision: YieldDecision | None) -> bytes:
    ttc, agent = min_ttc(decision)
    kind = decision.decision.kind if decision else None
    return json.dumps({
        "stamp": state.stamp, "ego_speed": ego.speed if ego else None, "target_speed": state.target_speed,
        "state": state.state, "state_code": STATES.index(state.state), "decision": kind,
        "decision_code": DECISIONS.index(kind) if kind else None, "min_ttc": ttc, "min_ttc_agent": agent,
    }).encode()


class Visualizer:
    """What the viewer shows, message by message: ``visuals(path, message, ns)`` gives the
    visual messages one wire message makes (none for most), keeping the map, ego and the
    latest decision for the ones that need them."""

    def __init__(self) -> None:
        self.lanes: MapLanes | None = None
        self.stops: StopLines | None = None
        self.ego: EgoState | None = None
        self.decision: YieldDecision | None = None
        self._said: tuple | None = None  # the last decision told on the log
        self._state: str | None = None

    def visuals(self, path: str, message: Any, ns: int) -> list[Visual]:
        if isinstance(message, MapLanes | StopLines):
            return self._map(message, ns)
        if isinstance(message, EgoState):
            self.ego = message
            return [Visual("ego", "foxglove.SceneUpdate", ego_scene(message, ns))]
        if isinstance(message, ObjectList):
            return [Visual("objects", "foxglove.SceneUpdate", objects_scene(message, ns))]
        if isinstance(message, v2.PredictedObjects | v3.PredictedObjects):
            return [Visual("predictions", "foxglove.SceneUpdate", predictions_scene(message, ns))]
        if isinstance(message, YieldDecision):
            return self._decision(message, ns)
        if isinstance(message, BehaviorState):
            return self._behaviour(message, ns)
        return []

    def _map(self, message: MapLanes | StopLines, ns: int) -> list[Visual]:
        old = self.lanes if isinstance(message, MapLanes) else self.stops
        if old is not None and old.content_hash == message.content_hash:
            return []  # a periodic republish
        if isinstance(message, MapLanes):
            self.lanes = message
        else:
            self.stops = message
        return [Visual("map", "foxglove.SceneUpdate", map_scene(self.lanes, self.stops, ns))]

    def _decision(self, message: YieldDecision, ns: int) -> list[Visual]:
        self.decision = message
        out = [Visual("decision", "foxglove.SceneUpdate", decision_scene(message, self.stops, ns))]
        d = message.decision
        said = (d.kind, tuple(getattr(d, "yield_to", ())))
        if said != self._said:
            self._said = said
            level = {"yield": fx.LogLevel.Warning, "fail_safe": fx.LogLevel.Error}.get(d.kind, fx.LogLevel.Info)
            reason = getattr(d, "reason", "")
            text = f"t={message.source_stamp:.1f} {decision_text(message)}" + (f": {reason}" if reason else "")
            out.append(Visual("log", "foxglove.Log", log_line(ns, "yield_decider", level, text)))
        return out

    def _behaviour(self, message: BehaviorState, ns: int) -> list[Visual]:
        out = [Visual("plot", PLOT_SCHEMA["title"], plot_row(message, self.ego, self.decision))]
        if message.state != self._state:
            self._state = message.state
            text = f"t={message.stamp:.1f} FSM {message.state}: {message.reason}"
            out.append(Visual("log", "foxglove.Log", log_line(ns, "fsm", fx.LogLevel.Info, text)))
        return out
