"""Unprotected U-turns: ego turns round through a median opening of a divided road (median
6-20 m, 1-2 lanes a carriageway) from a turn lane of its own and merges into the far
carriageway's inner lane, giving way to its traffic. The priority flow is the far
carriageway's."""

import random

from giveway.sim.generator.layout import Connection, Edge, Layout, Node, Stream

HALF = 200.0  # [m] of road each side of the opening


def layout(rng: random.Random) -> Layout:
    lanes = rng.choice((1, 2))
    median = rng.uniform(6.0, 20.0)
    speed = rng.choice((13.89, 16.67, 19.44))
    h = median / 2
    nodes = [
        Node("W1", -HALF, -h, "dead_end"),
        Node("CE", 0.0, -h),
        Node("E1", HALF, -h, "dead_end"),
        Node("E2", HALF, h, "dead_end"),
        Node("CW", 0.0, h),
        Node("W2", -HALF, h, "dead_end"),
    ]
    turn_speed = 8.33 if median >= 10.0 else 5.56
    edges = [
        Edge("EB_in", "W1", "CE", lanes + 1, speed, 2),
        Edge("EB_out", "CE", "E1", lanes, speed, 2),
        Edge("WB_in", "E2", "CW", lanes, speed, 2),
        Edge("WB_out", "CW", "W2", lanes, speed, 2),
        Edge("median", "CE", "CW", 1, turn_speed, 1),
    ]
    connections = [Connection("EB_in", "EB_out", k, k) for k in range(lanes)]
    connections += [Connection("WB_in", "WB_out", k, k) for k in range(lanes)]
    connections += [
        Connection("EB_in", "median", lanes, 0),
        Connection("median", "WB_out", 0, lanes - 1),
    ]
    streams = [Stream(("WB_in", "WB_out"), 1.0 / lanes, str(k)) for k in range(lanes)]
    streams += [Stream(("EB_in", "EB_out"), 0.3 / lanes, str(k)) for k in range(lanes)]
    return Layout(
        family="u_turn",
        nodes=nodes,
        edges=edges,
        ego_edges=("EB_in", "median", "WB_out"),
        ego_lane=str(lanes),
        streams=streams,
        connections=connections,
        drawn={"lanes": lanes, "median_m": round(median, 1), "speed_mps": speed},
    )
