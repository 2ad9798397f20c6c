"""Priority crossroads: a minor road crosses the main road at 60-120°, 1-2 lanes per approach,
a yield or a stop sign; ego comes from the minor road and goes straight, left or right by a
drawn turn mix. The priority flow is the main road's, both directions."""

import math
import random

from giveway.sim.generator.layout import Edge, Layout, Node, Stream, polar

MAIN_HALF = 200.0  # [m]
MINOR_HALF = 150.0  # [m]


def layout(rng: random.Random) -> Layout:
    angle = math.radians(rng.uniform(60.0, 120.0))
    main_lanes, minor_lanes = rng.choice((1, 2)), rng.choice((1, 1, 2))
    main_speed = rng.choice((13.89, 16.67))
    stop = rng.random() < 0.3
    turn = rng.choices(("straight", "left", "right"), weights=(0.5, 0.3, 0.2))[0]
    nodes = [
        Node("C", 0.0, 0.0, "priority_stop" if stop else "priority"),
        Node("W", -MAIN_HALF, 0.0, "dead_end"),
        Node("E", MAIN_HALF, 0.0, "dead_end"),
        Node("N", *polar(MINOR_HALF, angle), "dead_end"),
        Node("S", *polar(MINOR_HALF, angle + math.pi), "dead_end"),
    ]
    edges = []
    for a, b, n, v, p in (
        ("W", "E", main_lanes, main_speed, 2),
        ("E", "W", main_lanes, main_speed, 2),
        ("S", "N", minor_lanes, 13.89, 1),
        ("N", "S", minor_lanes, 13.89, 1),
    ):
        edges += [Edge(f"{a}C", a, "C", n, v, p), Edge(f"C{b}", "C", b, n, v, p)]
    streams = [Stream(("WC", "CE"), 0.42 / main_lanes, str(k)) for k in range(main_lanes)]
    streams += [Stream(("EC", "CW"), 0.42 / main_lanes, str(k)) for k in range(main_lanes)]
    streams += [
        Stream(("WC", "CN"), 0.04),
        Stream(("WC", "CS"), 0.04),
        Stream(("EC", "CS"), 0.04),
        Stream(("EC", "CN"), 0.04),
        Stream(("NC", "CS"), 0.05),
    ]
    exit_ = {"straight": "CN", "left": "CW", "right": "CE"}[turn]
    return Layout(
        family="crossroads",
        nodes=nodes,
        edges=edges,
        ego_edges=("SC", exit_),
        ego_lane="best",
        streams=streams,
        drawn={
            "minor_angle_deg": round(math.degrees(angle), 1),
            "main_lanes": main_lanes,
            "minor_lanes": minor_lanes,
            "main_speed_mps": main_speed,
            "sign": "stop" if stop else "yield",
            "ego_turn": turn,
        },
    )
