"""Scenarios: a SUMO network, a routes file with the traffic and the ego vehicle, and a seed.

The suite ``standard`` holds the six give-way areas checked in under
``giveway/sim/scenarios/<name>/`` as netconvert node/edge(/connection) files plus a
``traffic.yaml`` for the seeded generator. Generated give-way areas (``roundabout:17``, suites
``generated-train`` and ``generated-test``) come from :mod:`giveway.sim.generator`. A user's own
network goes through :func:`from_files` and is handled exactly like a suite scenario.

(This module sits beside the data folder of the same name: a module file wins over a
folder without ``__init__.py``, so ``giveway.sim.scenarios`` is this module.)
"""

import hashlib
import math
import random
import shutil
import subprocess
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import yaml

from giveway.sim import generator
from giveway.sim.generator.traffic import departures

DATA = Path(__file__).with_name("scenarios")
SUITES: dict[str, tuple[str, ...]] = {
    "standard": ("roundabout", "t_junction", "crossroads", "left_turn", "on_ramp", "u_turn"),
}
EGO_ID = "ego"
MAX_EGO_SHIFT = 60.0  # [s] seeded shift of ego's departure
WARMUP = 20.0  # [s] before ego's earliest departure, so priority streams reach the junction
TRAFFIC_TAIL = 150.0  # [s] of traffic after ego's latest departure

VTYPES = (
    # id, vClass, length [m], width [m], accel [m/s²], decel [m/s²], sigma, share of the traffic
    ("car", "passenger", 4.5, 1.8, 2.6, 4.5, 0.5, 0.85),
    ("van", "delivery", 6.5, 2.1, 2.0, 4.0, 0.5, 0.10),
    ("motorbike", "motorcycle", 2.2, 0.9, 3.5, 6.0, 0.5, 0.05),
)
EGO_VTYPE = ("ego_type", "passenger", 4.6, 1.9, 2.6, 4.5, 0.0)


@dataclass(frozen=True)
class Scenario:
    name: str
    net: Path
    routes: Path
    ego_id: str
    episode_seed: int
    sumo_seed: int
    ego_depart: float  # [s]
    density: float | None = None  # [veh/h] priority flow scale, suite scenarios only

    @property
    def stem(self) -> str:
        """The name as a file name (``roundabout:17`` → roundabout_17: SUMO reads host:port)."""
        return self.name.replace(":", "_")


def names(suite: str, per_family: int | None = None) -> tuple[str, ...]:
    """The scenarios of a suite or the one scenario named (several, comma-separated, in turn);
    ``per_family`` takes the first ones of every family of a generated suite."""
    if "," in suite:
        return tuple(n for part in suite.split(",") if part.strip() for n in names(part.strip(), per_family))
    if suite in SUITES:
        return SUITES[suite]
    if generator.is_generated(suite):
        if suite in generator.SUITES:
            return generator.suite(suite, per_family)
        generator.parse(suite)
        return (suite,)
    if (DATA / suite / "traffic.yaml").is_file():
        return (suite,)
    raise KeyError(
        f"unknown suite or scenario {suite!r}; suites: {sorted([*SUITES, *generator.SUITES])}, "
        f"scenarios: {available()} or a generated family:seed ({', '.join(generator.FAMILIES)})"
    )


def available() -> list[str]:
    return sorted(p.parent.name for p in DATA.glob("*/traffic.yaml"))


def build(name: str, workdir: str | Path, episode_seed: int) -> Scenario:
    """Build (or reuse) the network of suite scenario ``name`` and write this episode's routes."""
    if generator.is_generated(name):
        return _build_generated(name, Path(workdir), episode_seed)
    src = DATA / name
    if not (src / "traffic.yaml").is_file():
        raise KeyError(f"unknown scenario {name!r}; known: {available()}")
    out = Path(workdir) / name
    out.mkdir(parents=True, exist_ok=True)
    net = build_net(src, out / f"{name}.net.xml")
    traffic = yaml.safe_load((src / "traffic.yaml").read_text())
    rng = random.Random(f"{name}:{episode_seed}")
    densities = traffic["densities"]
    density = float(densities[episode_seed % len(densities)])
    ego_depart = WARMUP + rng.uniform(0.0, MAX_EGO_SHIFT)
    routes = out / f"{name}-{episode_seed}.rou.xml"
    routes.write_text(generate_routes(traffic, density, ego_depart, rng))
    return Scenario(
        name, net, routes, EGO_ID, episode_seed, _sumo_seed(name, episode_seed), ego_depart, density
    )


def _build_generated(name: str, workdir: Path, episode_seed: int) -> Scenario:
    lay, traffic, rng = generator.episode_traffic(name, episode_seed)
    src = generator.write_network(name, lay, workdir / "generated")
    net = build_net(src, src / f"{src.name}.net.xml")
    ego_depart = WARMUP + rng.uniform(0.0, MAX_EGO_SHIFT)
    routes = src / f"{src.name}-{episode_seed}.rou.xml"
    routes.write_text(
        generator.routes_xml(
            lay,
            traffic,
            rng,
            ego_id=EGO_ID,
            ego_depart=ego_depart,
            end=WARMUP + MAX_EGO_SHIFT + TRAFFIC_TAIL,
        )
    )
    return Scenario(
        name, net, routes, EGO_ID, episode_seed, _sumo_seed(name, episode_seed), ego_depart, traffic.density
    )


def build_net(src: Path, net: Path) -> Path:
    """netconvert the node/edge/connection files of ``src`` into ``net`` unless it is up to date."""
    name = src.name
    inputs = {
        "-n": src / f"{name}.nod.xml",
        "-e": src / f"{name}.edg.xml",
        "-x": src / f"{name}.con.xml",
    }
    present = {flag: p for flag, p in inputs.items() if p.is_file()}
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in present.values())).hexdigest()[:16]
    stamp = net.with_suffix(".hash")
    if net.is_file() and stamp.is_file() and stamp.read_text() == digest:
        return net
    netconvert = shutil.which("netconvert")
    if netconvert is None:
        raise RuntimeError(
            "netconvert (SUMO's network converter) is not on PATH: install SUMO (`pip install eclipse-sumo`,"
            " which puts it next to python, or your distribution's sumo package) and put its bin folder on PATH"
        )
    argv = [
        netconvert,
        *[a for flag, p in present.items() for a in (flag, str(p))],
        "-o",
        str(net),
        "--no-warnings",
    ]
    done = subprocess.run(argv, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(
            f"netconvert failed for {name}: {done.stderr.strip() or done.stdout.strip()}"
        )
    stamp.write_text(digest)
    return net


def generate_routes(traffic: dict, density: float, ego_depart: float, rng: random.Random) -> str:
    """Poisson priority streams (seeded, minimum headway) plus the ego vehicle, sorted by departure."""
    end = WARMUP + MAX_EGO_SHIFT + TRAFFIC_TAIL
    vehicles: list[tuple[float, str]] = []
    shares = [v[-1] for v in VTYPES]
    for i, stream in enumerate(traffic["streams"]):
        rate = density * float(stream["weight"]) / 3600.0  # [veh/s]
        if rate <= 0:
            continue
        lane = stream.get("lane", "best")
        route = " ".join(stream["edges"])
        for n, t in enumerate(departures(rate, end, rng)):
            vtype = rng.choices(VTYPES, weights=shares)[0][0]
            vehicles.append(
                (
                    t,
                    f'    <vehicle id="s{i}_{n}" type="{vtype}" depart="{t:.1f}" departLane="{lane}" '
                    f'departSpeed="max"><route edges="{route}"/></vehicle>',
                )
            )
    ego = traffic["ego"]
    vehicles.append(
        (
            ego_depart,
            f'    <vehicle id="{EGO_ID}" type="ego_type" depart="{ego_depart:.1f}" '
            f'departLane="{ego["depart_lane"]}" departPos="{ego["depart_pos"]}" departSpeed="max">'
            f'<route edges="{" ".join(ego["edges"])}"/></vehicle>',
        )
    )
    vehicles.sort(key=lambda v: v[0])
    lines = ["<routes>"]
    for vid, vclass, length, width, accel, decel, sigma, _ in VTYPES:
        lines.append(_vtype(vid, vclass, length, width, accel, decel, sigma))
    lines.append(_vtype(*EGO_VTYPE))
    lines += [v for _, v in vehicles]
    lines.append("</routes>")
    return "\n".join(lines) + "\n"


def _vtype(
    vid: str, vclass: str, length: float, width: float, accel: float, decel: float, sigma: float
) -> str:
    return (
        f'    <vType id="{vid}" vClass="{vclass}" length="{length}" width="{width}" accel="{accel}" '
        f'decel="{decel}" emergencyDecel="9.0" sigma="{sigma}"/>'
    )


def from_files(
    net: str | Path, routes: str | Path, ego_id: str, workdir: str | Path, episode_seed: int
) -> Scenario:
    """A user's network: the routes file is copied with ego's departure shifted by a seeded 0-60 s."""
    net, routes = Path(net), Path(routes)
    for p in (net, routes):
        if not p.is_file():
            raise FileNotFoundError(f"{p} does not exist")
    tree = ET.parse(routes)
    ego = next(
        (
            v
            for v in tree.getroot().iter()
            if v.tag in ("vehicle", "trip", "flow") and v.get("id") == ego_id
        ),
        None,
    )
    if ego is None or ego.tag != "vehicle" and ego.tag != "trip":
        raise ValueError(f"{routes} defines no <vehicle> or <trip> with id {ego_id!r}")
    rng = random.Random(f"{net.name}:{episode_seed}")
    try:
        base = float(ego.get("depart", "0"))
    except ValueError:
        raise ValueError(
            f"ego's depart {ego.get('depart')!r} must be a number of seconds"
        ) from None
    shift = rng.uniform(0.0, MAX_EGO_SHIFT)
    ego.set("depart", f"{base + shift:.1f}")
    _resort(tree.getroot())
    out = Path(workdir) / "custom"
    out.mkdir(parents=True, exist_ok=True)
    copy = out / f"{routes.stem}-{episode_seed}.rou.xml"
    tree.write(copy)
    return Scenario(
        net.stem.removesuffix(".net") or "custom",
        net.resolve(),
        copy,
        ego_id,
        episode_seed,
        _sumo_seed(net.name, episode_seed),
        base + shift,
    )


def _resort(root: ET.Element) -> None:
    # SUMO reads a routes file in order of departure: ego moved, so the vehicles are re-sorted stably.
    def depart(e: ET.Element) -> float:
        try:
            return float(e.get("depart", e.get("begin", "0")))
        except ValueError:
            return math.inf

    movable = [e for e in root if e.tag in ("vehicle", "trip", "flow")]
    if not movable:
        return
    first = list(root).index(movable[0])
    for e in movable:
        root.remove(e)
    for i, e in enumerate(sorted(movable, key=depart)):
        root.insert(first + i, e)


def _sumo_seed(name: str, episode_seed: int) -> int:
    return int(hashlib.sha256(f"{name}:{episode_seed}".encode()).hexdigest()[:7], 16)
