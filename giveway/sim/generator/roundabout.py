"""Roundabouts: 3-6 arms at uneven angles, a ring of 1-2 lanes and 12-35 m radius.

Ego enters from arm 0 and leaves by a drawn exit; every other arm sends traffic to every exit
but its own. The priority flow is the ring's flow at ego's entry."""

import math
import random

from giveway.sim.generator.layout import Edge, Layout, Node, Stream, arc, polar

ARM_LENGTH = 150.0  # [m]
ARM_SPEED = 13.89  # [m/s] 50 km/h
MIN_RING_ARC = 20.0  # [m] of ring between two arms
LATERAL_ACCEL = 2.5  # [m/s²] sets the ring's speed limit from its radius


def layout(rng: random.Random) -> Layout:
    radius = rng.uniform(12.0, 35.0)
    most = max(3, min(6, int(2 * math.pi * radius / MIN_RING_ARC)))
    arms = rng.randint(3, most)
    ring_lanes = 1 if radius < 18.0 else rng.choice((1, 2))
    spacing = 2 * math.pi / arms
    angles = [-math.pi / 2 + k * spacing + rng.uniform(-0.3, 0.3) * spacing for k in range(arms)]
    angles[0] = -math.pi / 2
    ring_speed = min(11.0, math.sqrt(LATERAL_ACCEL * radius))
    exit_arm = rng.randint(1, arms - 1)
    nodes, edges = [], []
    for k, a in enumerate(angles):
        nodes.append(Node(f"r{k}", *polar(radius, a)))
        nodes.append(Node(f"o{k}", *polar(radius + ARM_LENGTH, a), "dead_end"))
        edges.append(Edge(f"in_{k}", f"o{k}", f"r{k}", 1, ARM_SPEED, 1))
        edges.append(Edge(f"out_{k}", f"r{k}", f"o{k}", 1, ARM_SPEED, 1))
        nxt = (k + 1) % arms
        edges.append(
            Edge(
                f"ring_{k}",
                f"r{k}",
                f"r{nxt}",
                ring_lanes,
                ring_speed,
                2,
                arc(radius, a, angles[nxt]),
            )
        )
    return Layout(
        family="roundabout",
        nodes=nodes,
        edges=edges,
        ego_edges=_route(0, exit_arm, arms),
        ego_lane="0",
        streams=_streams(rng, arms),
        roundabout=(tuple(f"r{k}" for k in range(arms)), tuple(f"ring_{k}" for k in range(arms))),
        drawn={
            "arms": arms,
            "radius_m": round(radius, 1),
            "ring_lanes": ring_lanes,
            "arm_angles_deg": [round(math.degrees(a) % 360, 1) for a in angles],
            "ego_exit": exit_arm,
            "ring_speed_mps": round(ring_speed, 2),
        },
        density=(200.0, 1200.0 if ring_lanes == 1 else 1500.0),
    )


def _route(entry: int, exit_: int, arms: int) -> tuple[str, ...]:
    ring, k = [], entry
    while k != exit_:
        ring.append(f"ring_{k}")
        k = (k + 1) % arms
    return (f"in_{entry}", *ring, f"out_{exit_}")


def _passes_ego_entry(entry: int, exit_: int) -> bool:
    # counter-clockwise from ``entry`` to ``exit_``: it reaches r0 when it wraps round or leaves there
    return exit_ == 0 or exit_ < entry


def _streams(rng: random.Random, arms: int) -> list[Stream]:
    raw = []
    for i in range(1, arms):
        inflow = rng.uniform(0.5, 1.5)
        turns = {j: rng.uniform(0.2, 1.0) for j in range(arms) if j != i}
        total = sum(turns.values())
        raw += [(i, j, inflow * w / total) for j, w in turns.items()]
    at_entry = sum(w for i, j, w in raw if _passes_ego_entry(i, j))
    return [Stream(_route(i, j, arms), w / at_entry) for i, j, w in raw]
