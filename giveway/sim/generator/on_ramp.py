"""On-ramp merges: a ramp joins the right lane of a 1-3 lane road of 50-130 km/h after an
acceleration lane of 0-250 m, where ego gives way to the main road's traffic. The
acceleration lane runs beside the right lane and ends at the merge point; the priority flow is
the main road's, all lanes."""

import random

from giveway.sim.generator.layout import LANE_WIDTH, Connection, Edge, Layout, Node, Stream

UPSTREAM = 400.0  # [m] of main road before the merge
DOWNSTREAM = 300.0  # [m] after it


def layout(rng: random.Random) -> Layout:
    lanes = rng.choice((1, 2, 3))
    speed = rng.uniform(13.89, 36.11)
    ramp_speed = min(speed, rng.choice((13.89, 16.67, 19.44)))
    accel = 0.0 if rng.random() < 0.25 else rng.uniform(50.0, 250.0)
    y = -lanes * LANE_WIDTH  # the ramp's centre line: one lane width right of the right lane
    start = (-accel - 180.0, y - 38.6)
    curve = (start, (-accel - 60.0, y - 9.6), (-accel - 25.0, y - 1.6), (-accel - 5.0, y))
    nodes = [
        Node("M", 0.0, 0.0),
        Node("A", -UPSTREAM - accel, 0.0, "dead_end"),
        Node("B", DOWNSTREAM, 0.0, "dead_end"),
        Node("R", *start, "dead_end"),
    ]
    edges = [
        Edge("AM", "A", "M", lanes, speed, 3),
        Edge("MB", "M", "B", lanes, speed, 3),
    ]
    if accel > 0.0:
        nodes.append(Node("Q", -accel - 5.0, y))
        edges += [
            Edge("RQ", "R", "Q", 1, ramp_speed, 1, curve),
            Edge("QM", "Q", "M", 1, speed, 1, ((-accel - 5.0, y), (-5.0, y))),
        ]
        ego_edges: tuple[str, ...] = ("RQ", "QM", "MB")
        last = "QM"
    else:
        edges.append(Edge("RM", "R", "M", 1, ramp_speed, 1, curve))
        ego_edges, last = ("RM", "MB"), "RM"
    connections = [Connection("AM", "MB", k, k) for k in range(lanes)]
    connections.append(Connection(last, "MB", 0, 0))
    shares = [2.0 if k == 0 else 1.0 for k in range(lanes)]
    streams = [Stream(("AM", "MB"), s / sum(shares), str(k)) for k, s in enumerate(shares)]
    return Layout(
        family="on_ramp",
        nodes=nodes,
        edges=edges,
        ego_edges=ego_edges,
        ego_lane="0",
        streams=streams,
        connections=connections,
        drawn={
            "main_lanes": lanes,
            "main_speed_mps": round(speed, 2),
            "ramp_speed_mps": ramp_speed,
            "acceleration_lane_m": round(accel, 1),
        },
    )
