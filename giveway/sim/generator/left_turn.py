"""Unprotected left turns: ego turns left off a main road across 1-3 oncoming lanes, from a
left-turn pocket of its own or from a lane shared with through traffic. The priority flow is
the oncoming traffic's."""

import random

from giveway.sim.generator.layout import Connection, Edge, Layout, Node, Stream

MAIN_HALF = 200.0  # [m]
MINOR_HALF = 150.0  # [m]


def layout(rng: random.Random) -> Layout:
    lanes = rng.choice((1, 2, 3))
    pocket = rng.random() < 0.5
    speed = rng.choice((13.89, 16.67))
    nodes = [
        Node("C", 0.0, 0.0),
        Node("W", -MAIN_HALF, 0.0, "dead_end"),
        Node("E", MAIN_HALF, 0.0, "dead_end"),
        Node("N", 0.0, MINOR_HALF, "dead_end"),
        Node("S", 0.0, -MINOR_HALF, "dead_end"),
    ]
    ego_lanes = lanes + 1 if pocket else lanes
    edges = [
        Edge("WC", "W", "C", ego_lanes, speed, 2),
        Edge("CE", "C", "E", lanes, speed, 2),
        Edge("EC", "E", "C", lanes, speed, 2),
        Edge("CW", "C", "W", lanes, speed, 2),
        Edge("SC", "S", "C", 1, 13.89, 1),
        Edge("CS", "C", "S", 1, 13.89, 1),
        Edge("NC", "N", "C", 1, 13.89, 1),
        Edge("CN", "C", "N", 1, 13.89, 1),
    ]
    turn_lane = ego_lanes - 1
    connections = [Connection("WC", "CE", k, k) for k in range(lanes)]
    connections += [Connection("WC", "CS", 0, 0), Connection("WC", "CN", turn_lane, 0)]
    streams = [Stream(("EC", "CW"), 0.85 / lanes, str(k)) for k in range(lanes)]
    streams += [
        Stream(("EC", "CN"), 0.05),
        Stream(("EC", "CS"), 0.10),
        Stream(("SC", "CN"), 0.03),
        Stream(("NC", "CS"), 0.03),
    ]
    streams += [Stream(("WC", "CE"), 0.3 / lanes, str(k)) for k in range(lanes)]
    return Layout(
        family="left_turn",
        nodes=nodes,
        edges=edges,
        ego_edges=("WC", "CN"),
        ego_lane=str(turn_lane),
        streams=streams,
        connections=connections,
        drawn={"oncoming_lanes": lanes, "pocket": pocket, "main_speed_mps": speed},
    )
