"""T- and Y-junctions: a minor arm meets a straight main road at 40-140°, with a yield or a
stop sign; ego turns left or right out of the minor arm. The priority flow is the main road's,
both directions."""

import math
import random

from giveway.sim.generator.layout import Edge, Layout, Node, Stream, polar

MAIN_HALF = 200.0  # [m] main road each side of the junction
MINOR_LENGTH = 150.0  # [m]


def layout(rng: random.Random) -> Layout:
    angle = math.radians(rng.uniform(40.0, 140.0))
    lanes = rng.choice((1, 1, 2))
    main_speed = rng.choice((13.89, 16.67, 19.44))
    stop = rng.random() < 0.4
    left = rng.random() < 0.6
    nodes = [
        Node("C", 0.0, 0.0, "priority_stop" if stop else "priority"),
        Node("W", -MAIN_HALF, 0.0, "dead_end"),
        Node("E", MAIN_HALF, 0.0, "dead_end"),
        Node("S", *polar(MINOR_LENGTH, -angle), "dead_end"),
    ]
    edges = [
        Edge("WC", "W", "C", lanes, main_speed, 2),
        Edge("CE", "C", "E", lanes, main_speed, 2),
        Edge("EC", "E", "C", lanes, main_speed, 2),
        Edge("CW", "C", "W", lanes, main_speed, 2),
        Edge("SC", "S", "C", 1, 13.89, 1),
        Edge("CS", "C", "S", 1, 13.89, 1),
    ]
    streams = [Stream(("WC", "CE"), 0.45 / lanes, str(k)) for k in range(lanes)]
    streams += [Stream(("EC", "CW"), 0.45 / lanes, str(k)) for k in range(lanes)]
    streams += [Stream(("WC", "CS"), 0.05), Stream(("EC", "CS"), 0.05)]
    return Layout(
        family="t_junction",
        nodes=nodes,
        edges=edges,
        ego_edges=("SC", "CW" if left else "CE"),
        ego_lane="0",
        streams=streams,
        drawn={
            "minor_angle_deg": round(math.degrees(angle), 1),
            "main_lanes": lanes,
            "main_speed_mps": main_speed,
            "sign": "stop" if stop else "yield",
            "ego_turn": "left" if left else "right",
        },
    )
