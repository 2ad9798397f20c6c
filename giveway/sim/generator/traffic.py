"""One episode's traffic on a generated layout: the priority flow, the vehicle mix and the
drivers' imperfection drawn from the episode's seed, written as a SUMO routes file."""

import random
from collections.abc import Iterator
from dataclasses import dataclass

from giveway.sim.generator.layout import Layout

MIN_HEADWAY = 1.5  # [s] between generated departures of one stream

# id, vClass, length [m], width [m], accel [m/s²], decel [m/s²], max speed [m/s]
VEHICLES = (
    ("car", "passenger", 4.5, 1.8, 2.6, 4.5, 50.0),
    ("van", "delivery", 6.5, 2.1, 2.0, 4.0, 38.0),
    ("truck", "truck", 12.0, 2.5, 1.1, 4.0, 25.0),
    ("motorbike", "motorcycle", 2.2, 0.9, 3.5, 6.0, 50.0),
)
EGO_VTYPE = (
    '    <vType id="ego_type" vClass="passenger" length="4.6" width="1.9" accel="2.6" decel="4.5" '
    'emergencyDecel="9.0" sigma="0.0"/>'
)


@dataclass(frozen=True)
class Traffic:
    """What one episode drew: the figures a report groups by."""

    density: float  # [veh/h] priority flow at the give-way area
    mix: tuple[float, ...]  # share of each of VEHICLES
    sigma: float  # [-] SUMO's driver imperfection
    impatience: float  # [-] SUMO's readiness to force its way after waiting
    speed_factor: tuple[float, float]  # (mean, deviation) of the drivers' speed factor


def departures(rate: float, end: float, rng: random.Random) -> Iterator[float]:
    """[s] Poisson departures of one stream at ``rate`` [veh/s] until ``end``, at least
    ``MIN_HEADWAY`` apart; lazily, so a caller's own draws between them keep their order."""
    t = rng.expovariate(rate)
    while t < end:
        yield t
        t += max(MIN_HEADWAY, rng.expovariate(rate))


def draw(layout: Layout, rng: random.Random) -> Traffic:
    lo, hi = layout.density
    car = rng.uniform(0.6, 0.9)
    rest = [rng.uniform(0.2, 1.0) for _ in VEHICLES[1:]]
    mix = (car, *[(1.0 - car) * r / sum(rest) for r in rest])
    return Traffic(
        density=rng.uniform(lo, hi),
        mix=mix,
        sigma=rng.uniform(0.2, 0.8),
        impatience=rng.uniform(0.0, 0.5),
        speed_factor=(rng.uniform(0.95, 1.1), rng.uniform(0.05, 0.2)),
    )


def routes_xml(
    layout: Layout,
    traffic: Traffic,
    rng: random.Random,
    *,
    ego_id: str,
    ego_depart: float,
    end: float,
) -> str:
    """Poisson streams (seeded, minimum headway) until ``end`` [s] plus ego, sorted by departure."""
    vehicles: list[tuple[float, str]] = []
    ids = [v[0] for v in VEHICLES]
    for i, stream in enumerate(layout.streams):
        rate = traffic.density * stream.weight / 3600.0  # [veh/s]
        if rate <= 0.0:
            continue
        route = " ".join(stream.edges)
        for n, t in enumerate(departures(rate, end, rng)):
            vtype = rng.choices(ids, weights=traffic.mix)[0]
            vehicles.append(
                (
                    t,
                    f'    <vehicle id="s{i}_{n}" type="{vtype}" depart="{t:.1f}" departLane="{stream.lane}" '
                    f'departSpeed="max"><route edges="{route}"/></vehicle>',
                )
            )
    vehicles.append(
        (
            ego_depart,
            f'    <vehicle id="{ego_id}" type="ego_type" depart="{ego_depart:.1f}" '
            f'departLane="{layout.ego_lane}" departPos="10" departSpeed="max">'
            f'<route edges="{" ".join(layout.ego_edges)}"/></vehicle>',
        )
    )
    vehicles.sort(key=lambda v: v[0])
    mean, dev = traffic.speed_factor
    lines = ["<routes>"]
    for vid, vclass, length, width, accel, decel, vmax in VEHICLES:
        lines.append(
            f'    <vType id="{vid}" vClass="{vclass}" length="{length}" width="{width}" accel="{accel}" '
            f'decel="{decel}" emergencyDecel="9.0" maxSpeed="{vmax}" sigma="{traffic.sigma:.3f}" '
            f'impatience="{traffic.impatience:.3f}" speedFactor="normc({mean:.3f},{dev:.3f},0.7,1.4)"/>'
        )
    lines.append(EGO_VTYPE)
    lines += [v for _, v in vehicles]
    lines.append("</routes>")
    return "\n".join(lines) + "\n"
