"""Hand-built scenes for the yield decider's unit tests and benchmark: lanes as straight and arc
polylines, predictions as timed trajectories along lanes (paper Figures 1, 4 and 5).

Right-hand traffic, lanes 3.5 m wide, metres and radians in a flat map frame.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from giveway import geometry
from giveway.schemas.v1 import (
    Dimensions,
    EgoRoute,
    EgoState,
    Lane,
    MapLanes,
    Pose,
    StopLine,
    StopLines,
    TrackedObject,
)
from giveway.schemas.v2 import MapRef, Mode, PredictedObject, PredictedObjects
from giveway.schemas.v3 import from_v2
from giveway.services.yield_decider.inputs import DeciderInputs

STAMP = 100.0
HASH = "scenes00"


def straight(
    p0: tuple[float, float], p1: tuple[float, float], spacing: float = 1.0
) -> list[tuple[float, float, float]]:
    return [tuple(p) for p in geometry.resample(np.array([p0, p1], dtype=float), spacing).tolist()]


def arc(
    center: tuple[float, float], radius: float, a0: float, a1: float, spacing: float = 1.0
) -> list[tuple[float, float, float]]:
    """Arc from angle ``a0`` to ``a1`` [rad] (counter-clockwise when a1 > a0)."""
    n = max(2, int(math.ceil(abs(a1 - a0) * radius / spacing)) + 1)
    a = np.linspace(a0, a1, n)
    xy = np.column_stack((center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)))
    return [tuple(p) for p in np.column_stack((xy, geometry.headings(xy))).tolist()]


def lane(
    lane_id: str,
    waypoints,
    *,
    speed_limit: float = 13.89,
    junction: bool = False,
    successors: Sequence[str] = (),
) -> Lane:
    return Lane(
        id=lane_id,
        waypoints=waypoints,
        speed_limit=speed_limit,
        width=3.5,
        is_junction=junction,
        successors=list(successors),
    )


def rotate(waypoints, k: int) -> list[tuple[float, float, float]]:
    """Rotate by k·90° counter-clockwise about the origin."""
    a = k * math.pi / 2.0
    c, s = round(math.cos(a)), round(math.sin(a))
    return [
        (c * x - s * y, s * x + c * y, float(geometry.wrap_angle(yaw + a)))
        for x, y, yaw in waypoints
    ]


def polyline(lanes: Sequence[Lane]) -> tuple[np.ndarray, list[str]]:
    pts: list[tuple[float, float, float]] = []
    ids: list[str] = []
    for ln in lanes:
        for p in ln.waypoints:
            if pts and math.hypot(p[0] - pts[-1][0], p[1] - pts[-1][1]) < 1e-6:
                continue
            pts.append(p)
            ids.append(ln.id)
    return np.array(pts, dtype=float), ids


def route(lanes: Sequence[Lane], stamp: float = STAMP) -> EgoRoute:
    pts, ids = polyline(lanes)
    s = geometry.arc_lengths(pts[:, :2])
    return EgoRoute(
        stamp=stamp, waypoints=[tuple(p) for p in pts.tolist()], lane_ids=ids, arc_length=s.tolist()
    )


def along(
    lanes: Sequence[Lane],
    start: tuple[float, float],
    speed: float,
    horizon: float = 8.0,
    dt: float = 0.25,
    decel: float = 0.0,
) -> list[tuple[float, float, float, float, float]]:
    """A timed trajectory following ``lanes`` from the point nearest ``start``."""
    pts, _ = polyline(lanes)
    s0 = float(geometry.project(np.array([start]), pts).arc_length[0])
    t = np.arange(0.0, horizon + 1e-9, dt)
    v = np.maximum(speed - decel * t, 0.0)
    s = s0 + np.concatenate(([0.0], np.cumsum((v[1:] + v[:-1]) / 2.0 * dt)))
    end = geometry.arc_lengths(pts[:, :2])[-1]
    if s[-1] > end:
        raise ValueError("trajectory runs off the given lanes: give more lanes")
    at = geometry.point_at(pts, s)
    return [
        (float(a), float(x), float(y), float(yaw), float(vv))
        for a, (x, y, yaw), vv in zip(t, at, v, strict=True)
    ]


def agent(
    track_id: int,
    x: float,
    y: float,
    yaw: float,
    v: float,
    modes: Sequence[Mode],
    lane_ids: Sequence[str],
    length: float = 4.5,
    width: float = 1.8,
) -> PredictedObject:
    obj = TrackedObject(track_id=track_id, x=x, y=y, yaw=yaw, v=v, length=length, width=width)
    return PredictedObject(object=obj, lane_ids=list(lane_ids), modes=list(modes))


def mode(kind: str, probability: float, lanes: Sequence[Lane], traj) -> Mode:
    """A v2 mode; ``traj`` is an (n, 5) array or a sequence of (t, x, y, yaw, v)."""
    return Mode(
        kind=kind,
        probability=probability,
        lane_ids=[ln.id for ln in lanes],
        trajectory=np.asarray(traj, dtype=float),
    )


def agent_on(
    track_id: int,
    lanes: Sequence[Lane],
    start: tuple[float, float],
    speed: float,
    *,
    kind: str = "forward",
    horizon: float = 8.0,
) -> PredictedObject:
    """An agent at the point of ``lanes`` nearest ``start`` with one constant-speed mode along them."""
    traj = along(lanes, start, speed, horizon)
    t0, x, y, yaw, _ = traj[0]
    if speed == 0.0:
        traj = [(t, x, y, yaw, 0.0) for t, *_ in traj]
    pts, ids = polyline(lanes)
    on = ids[int(geometry.project(np.array([start]), pts).segment[0]) + 1]
    return agent(track_id, x, y, yaw, speed, [mode(kind, 1.0, lanes, traj)], [on])


def ego_at(
    lanes: Sequence[Lane], start: tuple[float, float], speed: float, stamp: float = STAMP
) -> EgoState:
    pts, _ = polyline(lanes)
    x, y, yaw = geometry.point_at(pts, geometry.project(np.array([start]), pts).arc_length)[0]
    return EgoState(
        stamp=stamp,
        pose=Pose(x=float(x), y=float(y), yaw=float(yaw)),
        speed=speed,
        dimensions=Dimensions(length=4.5, width=1.8),
    )


def stop_line(
    line_id: str,
    ln: Lane,
    kind: str = "yield",
    right_of_way: Sequence[str] | None = None,
    by_link: dict[str, list[str]] | None = None,
) -> StopLine:
    x, y, yaw = ln.waypoints[-1]
    return StopLine(
        id=line_id,
        lane=ln.id,
        pose=Pose(x=x, y=y, yaw=yaw),
        kind=kind,
        source="scenes",
        right_of_way_lanes=list(right_of_way) if right_of_way is not None else None,
        right_of_way_by_link=by_link,
    )


@dataclass
class Scene:
    lanes: dict[str, Lane]
    stop_lines: list[StopLine]
    ego_route: list[str]
    ego: EgoState
    agents: list[PredictedObject] = field(default_factory=list)
    notes: dict[str, float] = field(default_factory=dict)

    def path(self, *ids: str) -> list[Lane]:
        return [self.lanes[i] for i in ids]

    def inputs(self, stamp: float = STAMP) -> DeciderInputs:
        # built as v2 (a model per agent and mode), decided on as the pipeline's v3
        preds = from_v2(PredictedObjects(
            stamp=stamp, source_stamp=stamp, source_seq=7, objects=self.agents,
            map=MapRef(map_id="scenes", content_hash=HASH),
        ))
        return DeciderInputs(
            predictions=preds,
            ego=self.ego,
            route=route(self.path(*self.ego_route)),
            stop_lines=StopLines(map_id="scenes", content_hash=HASH, stop_lines=self.stop_lines),
            lanes=MapLanes(map_id="scenes", content_hash=HASH, lanes=list(self.lanes.values())),
        )


# -- a four-way intersection: arm k is the south arm rotated by k·90° (S, E, N, W) -------------
ARMS = 4
HALF = 6.0  # [m] from the centre to the junction edge


def four_way(arm_length: float = 80.0) -> dict[str, Lane]:
    base = {
        "in": straight((1.75, -arm_length), (1.75, -HALF)),
        "out": straight((-1.75, -HALF), (-1.75, -arm_length)),
        "s": straight((1.75, -HALF), (1.75, HALF)),
        "l": arc((-HALF, -HALF), HALF + 1.75, 0.0, math.pi / 2.0),
        "r": arc((HALF, -HALF), HALF - 1.75, math.pi, math.pi / 2.0),
    }
    lanes: dict[str, Lane] = {}
    for k in range(ARMS):
        lanes[f"in_{k}"] = lane(
            f"in_{k}", rotate(base["in"], k), successors=[f"j_{k}_{t}" for t in "slr"]
        )
        lanes[f"out_{k}"] = lane(f"out_{k}", rotate(base["out"], k))
        targets = {"s": (k + 2) % ARMS, "l": (k + 3) % ARMS, "r": (k + 1) % ARMS}
        for t, target in targets.items():
            lanes[f"j_{k}_{t}"] = lane(
                f"j_{k}_{t}", rotate(base[t], k), junction=True, successors=[f"out_{target}"]
            )
    return lanes


def figure4() -> Scene:
    """Paper Figure 4: A1 joins ego's lane before the yield line, A2 follows ego's route,
    A3 comes along the priority road and crosses ego's path."""
    lanes = four_way()
    lanes["drive"] = lane("drive", straight((14.0, -34.0), (1.75, -20.0)), successors=["in_0"])
    sc = Scene(
        lanes,
        [stop_line("sl_0", lanes["in_0"]), stop_line("sl_2", lanes["in_2"])],
        ["in_0", "j_0_s", "out_2"],
        ego_at([lanes["in_0"]], (1.75, -35.0), 8.0),
    )
    # A1 drives the driveway into ego's lane 15 m before the line, then straight on
    a1_lanes = [lanes["drive"], lanes["in_0"], lanes["j_0_s"], lanes["out_2"]]
    a1_traj = along(a1_lanes, (10.0, -29.4), 6.0)
    _, x, y, yaw, _ = a1_traj[0]
    a1 = agent(1, x, y, yaw, 6.0, [mode("forward", 1.0, a1_lanes, a1_traj)], ["drive"])
    # A2 drives ahead of ego in ego's lane
    a2 = agent_on(2, sc.path("in_0", "j_0_s", "out_2"), (1.75, -14.0), 6.0)
    # A3 on the priority road from the west: straight on (likely) or turning right (less likely)
    a3_s = sc.path("in_3", "j_3_s", "out_1")
    a3_r = sc.path("in_3", "j_3_r", "out_0")
    t_s = along(a3_s, (-25.0, -1.75), 10.0)
    t_r = along(a3_r, (-25.0, -1.75), 10.0)
    _, x, y, yaw, _ = t_s[0]
    a3 = agent(
        3,
        x,
        y,
        yaw,
        10.0,
        [mode("forward", 0.7, a3_s, t_s), mode("right", 0.3, a3_r, t_r)],
        ["in_3"],
    )
    sc.agents = [a1, a2, a3]
    # where A3's lane crosses ego's route (ego route starts at y = -80)
    sc.notes["s_cross"] = 80.0 - 1.75
    return sc


def roundabout(
    ring_agent_angle: float = math.radians(-130.0), ring_agent_speed: float = 8.0
) -> Scene:
    """Figure 1e: ego enters a one-lane roundabout (radius 15 m) from the south and must give way to the ring."""
    r = 15.0
    a_in, a_out = math.radians(-70.0), math.radians(70.0)
    entry_x = r * math.cos(a_in)
    lanes = {
        "entry_s": lane(
            "entry_s",
            straight((entry_x, -60.0), (entry_x, r * math.sin(a_in))),
            successors=["ring_b"],
        ),
        "ring_a": lane(
            "ring_a",
            arc((0, 0), r, math.radians(-180.0), a_in),
            speed_limit=8.33,
            successors=["ring_b"],
        ),
        "ring_b": lane(
            "ring_b", arc((0, 0), r, a_in, a_out), speed_limit=8.33, successors=["ring_c", "exit_n"]
        ),
        "ring_c": lane(
            "ring_c",
            arc((0, 0), r, a_out, math.radians(180.0)),
            speed_limit=8.33,
            successors=["ring_a"],
        ),
        "exit_n": lane(
            "exit_n",
            straight((r * math.cos(a_out), r * math.sin(a_out)), (r * math.cos(a_out), 60.0)),
        ),
    }
    ring_full = [lanes["ring_a"], lanes["ring_b"], lanes["ring_c"]]
    sc = Scene(
        lanes,
        [stop_line("sl_entry_s", lanes["entry_s"], right_of_way=["ring_a", "ring_c"])],
        ["entry_s", "ring_b", "exit_n"],
        ego_at([lanes["entry_s"]], (entry_x, -30.0), 6.0),
    )
    start = (r * math.cos(ring_agent_angle), r * math.sin(ring_agent_angle))
    sc.agents = [agent_on(10, ring_full, start, ring_agent_speed)]
    return sc


def roundabout_later_entry(
    agent_x: float = 50.0, agent_speed: float = 8.0, *, ego_y: float = -35.0, priority: Sequence[str] = ("ring_b1",)
) -> Scene:
    """The roundabout with a second entry from the east, joining the ring at 10° after ego's
    entry: ego enters from the south, drives round past the east entry and leaves to the
    north. A car on the east entry (``agent_x`` [m], towards the ring) must give way there
    to the ring lanes ``priority`` (the map's list for its link)."""
    r = 15.0
    a_in, a_e, a_out = math.radians(-70.0), math.radians(10.0), math.radians(70.0)
    entry_x = r * math.cos(a_in)
    join = (r * math.cos(a_e), r * math.sin(a_e))
    lanes = {
        "entry_s": lane("entry_s", straight((entry_x, -60.0), (entry_x, r * math.sin(a_in))), successors=["ring_b1"]),
        "ring_a": lane("ring_a", arc((0, 0), r, math.radians(-180.0), a_in), speed_limit=8.33, successors=["ring_b1"]),
        "ring_b1": lane("ring_b1", arc((0, 0), r, a_in, a_e), speed_limit=8.33, successors=["ring_b2"]),
        "ring_b2": lane("ring_b2", arc((0, 0), r, a_e, a_out), speed_limit=8.33, successors=["ring_c", "exit_n"]),
        "ring_c": lane("ring_c", arc((0, 0), r, a_out, math.radians(180.0)), speed_limit=8.33, successors=["ring_a"]),
        "exit_n": lane("exit_n", straight((r * math.cos(a_out), r * math.sin(a_out)), (r * math.cos(a_out), 150.0))),
        "entry_e": lane("entry_e", straight((90.0, 0.0), (r + 4.0, 0.0)), successors=["j_e"]),
        "j_e": lane("j_e", straight((r + 4.0, 0.0), join), junction=True, successors=["ring_b2"]),
    }
    sc = Scene(
        lanes,
        [
            stop_line("sl_entry_s", lanes["entry_s"], right_of_way=["ring_a", "ring_c"]),
            stop_line("sl_entry_e", lanes["entry_e"], right_of_way=list(priority), by_link={"j_e": list(priority)}),
        ],
        ["entry_s", "ring_b1", "ring_b2", "exit_n"],
        ego_at([lanes["entry_s"]], (entry_x, ego_y), 6.0),
    )
    sc.agents = [agent_on(20, sc.path("entry_e", "j_e", "ring_b2", "exit_n"), (agent_x, 0.0), agent_speed)]
    return sc


def t_junction() -> Scene:
    """Figure 1d: ego leaves the stem of a T to the left; main-road traffic from the right
    joins ego's target lane (close: yield) and from the left crosses its path (far: no conflict)."""
    full = four_way()
    lanes = {
        k: v
        for k, v in full.items()
        if not k.startswith(("in_2", "out_2", "j_2")) and k not in ("j_0_s", "j_1_r", "j_3_l")
    }
    sc = Scene(
        lanes,
        [stop_line("sl_stem", lanes["in_0"])],
        ["in_0", "j_0_l", "out_3"],
        ego_at([lanes["in_0"]], (1.75, -20.0), 6.0),
    )
    sc.agents = [
        agent_on(20, sc.path("in_1", "j_1_s", "out_3"), (30.0, 1.75), 10.0),
        agent_on(21, sc.path("in_3", "j_3_s", "out_1"), (-75.0, -1.75), 8.0),
    ]
    return sc


def left_turn(oncoming_y: float = 35.0, oncoming_speed: float = 12.0) -> Scene:
    """Figure 1b: unprotected left turn; the oncoming car goes straight across ego's turn."""
    lanes = four_way()
    sc = Scene(
        lanes,
        [stop_line("sl_left", lanes["in_0"])],
        ["in_0", "j_0_l", "out_3"],
        ego_at([lanes["in_0"]], (1.75, -20.0), 6.0),
    )
    sc.agents = [
        agent_on(30, sc.path("in_2", "j_2_s", "out_0"), (-1.75, oncoming_y), oncoming_speed)
    ]
    return sc


def all_way_stop(ego_y: float = -8.5, ego_speed: float = 0.0) -> Scene:
    """A 4-way stop: every arm's lane ends at an all_way_stop line (``aws_k``); ego comes
    from the south and goes straight on; no agents (``at_line`` places them)."""
    lanes = four_way()
    lines = [stop_line(f"aws_{k}", lanes[f"in_{k}"], kind="all_way_stop") for k in range(ARMS)]
    return Scene(lanes, lines, ["in_0", "j_0_s", "out_2"], ego_at([lanes["in_0"]], (1.75, ego_y), ego_speed))


def at_line(
    sc: Scene, track_id: int, arm: int, *, back: float = 2.5, speed: float = 0.0, turn: str = "s"
) -> PredictedObject:
    """An agent on arm ``arm`` (1 east, 2 north, 3 west) taking ``turn`` (s straight, l left,
    r right), its centre ``back`` [m] before its line (negative: past it), at ``speed``."""
    target = {"s": 2, "l": 3, "r": 1}[turn]
    c, s = math.cos(arm * math.pi / 2.0), math.sin(arm * math.pi / 2.0)
    x, y = 1.75, -HALF - back  # on the south arm, then turned to arm ``arm``
    return agent_on(
        track_id,
        sc.path(f"in_{arm}", f"j_{arm}_{turn}", f"out_{(arm + target) % ARMS}"),
        (x * c - y * s, x * s + y * c),
        speed,
    )


def highway_merge(main_x: float = -70.0) -> Scene:
    """Figure 1c: ego merges from an on-ramp into the right lane of a highway."""
    lanes = {
        "m1": lane("m1", straight((-250.0, 0.0), (0.0, 0.0)), speed_limit=33.3, successors=["m2"]),
        "m2": lane("m2", straight((0.0, 0.0), (250.0, 0.0)), speed_limit=33.3),
        "ramp": lane(
            "ramp", straight((-80.0, -12.0), (0.0, 0.0)), speed_limit=22.2, successors=["m2"]
        ),
    }
    sc = Scene(
        lanes,
        [stop_line("sl_ramp", lanes["ramp"])],
        ["ramp", "m2"],
        ego_at([lanes["ramp"]], (-39.5, -5.9), 12.0),
    )
    sc.agents = [agent_on(40, sc.path("m1", "m2"), (main_x, 0.0), 25.0)]
    return sc


def overtaking() -> Scene:
    """A faster car overtakes ego on the left before a yield line and may cut in ahead of ego:
    not a vehicle with priority (Autoware users report false stops for exactly this)."""
    lanes = {
        "r": lane("r", straight((1.75, -100.0), (1.75, -HALF)), successors=["jr"]),
        "l": lane(
            "l",
            straight((-1.75, -100.0), (-1.75, -HALF)),
            successors=["jl"],
        ),
        "jr": lane(
            "jr", straight((1.75, -HALF), (1.75, HALF)), junction=True, successors=["out_r"]
        ),
        "jl": lane(
            "jl", straight((-1.75, -HALF), (-1.75, HALF)), junction=True, successors=["out_l"]
        ),
        "out_r": lane("out_r", straight((1.75, HALF), (1.75, 100.0))),
        "out_l": lane("out_l", straight((-1.75, HALF), (-1.75, 100.0))),
        "cut": lane("cut", straight((-1.75, -50.0), (1.75, -30.0)), successors=["r"]),
    }
    sc = Scene(
        lanes,
        [stop_line("sl_r", lanes["r"]), stop_line("sl_l", lanes["l"])],
        ["r", "jr", "out_r"],
        ego_at([lanes["r"]], (1.75, -45.0), 8.0),
    )
    straight_on = sc.path("l", "jl", "out_l")
    cut_in = sc.path("cut", "r", "jr", "out_r")
    t_fwd = along(straight_on, (-1.75, -50.0), 14.0)
    t_cut = along(cut_in, (-1.75, -50.0), 14.0)
    _, x, y, yaw, _ = t_fwd[0]
    sc.agents = [
        agent(
            50,
            x,
            y,
            yaw,
            14.0,
            [mode("forward", 0.7, straight_on, t_fwd), mode("right", 0.3, cut_in, t_cut)],
            ["l"],
        ),
        # and one closing in from behind in ego's own lane
        agent_on(51, sc.path("r", "jr", "out_r"), (1.75, -60.0), 11.0),
    ]
    return sc


def crowded(n_agents: int, seed: int = 0) -> Scene:
    """Figure 4's intersection with ``n_agents`` on random lanes, speeds and three modes each (benchmark)."""
    rng = np.random.default_rng(seed)
    sc = figure4()
    lanes = sc.lanes
    agents: list[PredictedObject] = []
    for i in range(n_agents):
        k = int(rng.integers(ARMS))
        start_y = -float(rng.uniform(8.0, 75.0))
        x, y, _ = rotate([(1.75, start_y, 0.0)], k)[0]
        speed = float(rng.uniform(0.0, 12.0))
        probs = rng.dirichlet(np.ones(3))
        modes = []
        for (t, kind), p in zip(
            (("s", "forward"), ("l", "left"), ("r", "right")), probs, strict=True
        ):
            target = {"s": (k + 2) % ARMS, "l": (k + 3) % ARMS, "r": (k + 1) % ARMS}[t]
            path = [lanes[f"in_{k}"], lanes[f"j_{k}_{t}"], lanes[f"out_{target}"]]
            traj = along(path, (x, y), speed, horizon=6.0)
            modes.append(mode(kind, float(p), path, traj))
        probs_sum = sum(m.probability for m in modes)
        modes = [m.model_copy(update={"probability": m.probability / probs_sum}) for m in modes]
        _, ax, ay, ayaw, _ = modes[0].trajectory[0]
        agents.append(agent(100 + i, ax, ay, ayaw, speed, modes, [f"in_{k}"]))
    sc.agents = agents
    return sc
