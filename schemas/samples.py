"""One realistic sample message per schema and major version: the golden payloads are made from these.

Producers' and consumers' contract tests share them: a producer's output must
decode like them, a consumer must accept them. ``golden_bytes(name)`` reads the
committed payload of a schema; those files are never rewritten by tests, so a
change that breaks an old payload fails. ``samples()`` gives each schema at the
version the pipeline uses, ``versioned_samples()`` every registered version.
"""

from importlib import resources

import numpy as np
from pydantic import BaseModel

from giveway.schemas import v1, v2, v3
from giveway.schemas.registry import MODELS

_WAYPOINTS = [(float(x), 0.0, 0.0) for x in range(0, 21, 5)]


def samples() -> dict[str, BaseModel]:
    """The sample of every schema at the major version the pipeline uses."""
    every = versioned_samples()
    return {name: every[name, major] for name, (_, major, _) in MODELS.items()}


def versioned_samples() -> dict[tuple[str, int], BaseModel]:
    """The sample of every registered (schema, major version)."""
    v1_samples = _v1_samples()
    car = v1_samples["ObjectList"].objects[0]
    (old,) = v1_samples["PredictedObjects"].objects
    (mode,) = old.modes
    v2_mode = v2.Mode(
        kind=mode.kind, probability=mode.probability, lane_ids=mode.lane_ids,
        trajectory=np.array(mode.trajectory, dtype=float),
    )
    v2_sample = v2.PredictedObjects(
        stamp=12.5, source_stamp=12.5, source_seq=41,
        objects=[v2.PredictedObject(object=car, lane_ids=old.lane_ids, modes=[v2_mode])],
    )
    return {
        **{(name, 1): message for name, message in v1_samples.items()},
        ("PredictedObjects", 2): v2_sample,
        ("PredictedObjects", 3): v3.from_v2(v2_sample),
    }


def _v1_samples() -> dict[str, BaseModel]:
    car = v1.TrackedObject(track_id=7, x=40.0, y=-3.5, yaw=1.5708, v=8.3, width=1.8, length=4.5, object_class="car")
    return {**_v1_map(), **_v1_ego(), **_v1_stages(car), **_v1_service_messages()}


def _v1_map() -> dict[str, BaseModel]:
    """The map's latched streams."""
    return {
        "MapLanes": v1.MapLanes(
            map_id="sample",
            content_hash="0123456789abcdef",
            lanes=[
                v1.Lane(id="a", waypoints=_WAYPOINTS, successors=["b"], speed_limit=13.9, width=3.5),
                v1.Lane(id="b", waypoints=[(20.0, 0.0, 0.0), (30.0, 0.0, 0.0)], predecessors=["a"], speed_limit=13.9,
                        width=3.5, is_junction=True),
            ],
        ),
        "StopLines": v1.StopLines(
            map_id="sample",
            content_hash="0123456789abcdef",
            stop_lines=[v1.StopLine(id="stop:a", lane="a", pose=v1.Pose(x=20.0, y=0.0, yaw=0.0), kind="yield",
                                    source="45236", right_of_way_lanes=["c"])],
        ),
    }


def _v1_ego() -> dict[str, BaseModel]:
    """Ego's state and route."""
    return {
        "EgoState": v1.EgoState(
            stamp=12.5, pose=v1.Pose(x=3.0, y=0.0, yaw=0.0), speed=6.0, acceleration=-0.5,
            dimensions=v1.Dimensions(length=4.8, width=1.9, height=1.6),
        ),
        "EgoRoute": v1.EgoRoute(
            stamp=12.5,
            waypoints=_WAYPOINTS,
            lane_ids=["a", "a", "a", "a", "a"],
            arc_length=[0.0, 5.0, 10.0, 15.0, 20.0],
        ),
    }


def _v1_stages(car: v1.TrackedObject) -> dict[str, BaseModel]:
    """What each stage of the pipeline publishes about ``car``."""
    mode = v1.Mode(
        kind="forward",
        probability=1.0,
        lane_ids=["in_north", "ring_2"],
        trajectory=[(0.0, 40.0, -3.5, 1.5708, 8.3), (0.5, 40.0, 0.65, 1.5708, 8.3), (1.0, 40.0, 4.8, 1.5708, 8.3)],
    )
    verdict = v1.AgentVerdict(
        track_id=7, verdict="collision", lateral_offset=-12.0, heading_difference=1.57, mode_index=0,
        mode_kind="forward", probability=1.0, ttc=0.8, lateral_gap=0.4, longitudinal_gap=1.2, conflict_arc_length=31.0,
    )
    return {
        "ObjectList": v1.ObjectList(stamp=12.5, objects=[car]),
        "PredictedObjects": v1.PredictedObjects(
            stamp=12.5, source_stamp=12.5, source_seq=41,
            objects=[v1.PredictedObject(object=car, lane_ids=["in_north"], modes=[mode])],
        ),
        "YieldDecision": v1.YieldDecision(
            stamp=12.5, source_stamp=12.5, source_seq=41,
            decision=v1.Yield(stop_line="stop:a", distance_to_stop_line=17.0, yield_to=[7], min_ttc=0.8,
                              reason="vehicle 7 reaches the conflict 0.8 s from ego", agents=[verdict]),
            leader=v1.Leader(track_id=9, gap=25.0, speed=5.0),
        ),
        "BehaviorState": v1.BehaviorState(
            stamp=12.5, state="YieldStop", target_speed=4.2, stop_distance=17.0, deceleration=1.1, since=12.1,
            reason="yield to 7 (ttc 0.8 s)", source_stamp=12.5, source_seq=41,
        ),
    }


def _v1_service_messages() -> dict[str, BaseModel]:
    """Diagnostics and the map's queries."""
    return {
        "Diagnostics": v1.Diagnostics(
            stamp=1700000000.0, service="prediction", counters={"received/perception/objects": 10},
            rejections=[
                v1.Rejection(stream="perception/objects", reason="payload.objects[0].x: finite number", stamp=1.0)
            ],
            stale_inputs=["map/lanes"],
        ),
        "RouteRequest": v1.RouteRequest(from_lane="a", to_lane="b"),
        "NearestLaneRequest": v1.NearestLaneRequest(pose=v1.Pose(x=3.0, y=0.2, yaw=0.0)),
        "NearestLaneReply": v1.NearestLaneReply(lane="a", lateral_offset=0.2, arc_length=3.0, heading_difference=0.0),
    }


def golden_bytes(schema: str, major: int = 1) -> bytes:
    return (resources.files("giveway.schemas") / "golden" / f"v{major}" / f"{schema}.msgpack").read_bytes()
