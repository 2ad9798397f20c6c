"""Generated give-way areas: a family and a seed (``roundabout:17``) name one reproducible
network, built with netconvert at run time; each episode draws its own traffic.

Families: roundabout, t_junction (T and Y), crossroads, left_turn, on_ramp, u_turn. Suites
``generated-train`` and ``generated-test`` hold ``PER_FAMILY`` scenarios of every family from
disjoint seed ranges: tune on train, report on test.
"""

import random
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from giveway.sim.generator import crossroads, left_turn, on_ramp, roundabout, t_junction, u_turn
from giveway.sim.generator.layout import Layout
from giveway.sim.generator.traffic import Traffic, draw, routes_xml

FAMILIES: dict[str, Callable[[random.Random], Layout]] = {
    "roundabout": roundabout.layout,
    "t_junction": t_junction.layout,
    "crossroads": crossroads.layout,
    "left_turn": left_turn.layout,
    "on_ramp": on_ramp.layout,
    "u_turn": u_turn.layout,
}
PER_FAMILY = 50
TEST_SEEDS = 10_000  # seeds below are train's, from here on test's
SUITES = {
    "generated-train": range(0, PER_FAMILY),
    "generated-test": range(TEST_SEEDS, TEST_SEEDS + PER_FAMILY),
}


@dataclass(frozen=True)
class Name:
    family: str
    seed: int

    def __str__(self) -> str:
        return f"{self.family}:{self.seed}"

    @property
    def split(self) -> str:
        return "test" if self.seed >= TEST_SEEDS else "train"


def parse(name: str) -> Name:
    """``family:seed`` → Name; a clear error for anything else."""
    family, sep, seed = name.partition(":")
    if not sep or family not in FAMILIES or not seed.isdigit():
        raise KeyError(
            f"generated scenario names are family:seed with a seed ≥ 0, e.g. roundabout:17; "
            f"got {name!r}; families: {', '.join(FAMILIES)}"
        )
    return Name(family, int(seed))


def is_generated(name: str) -> bool:
    return ":" in name or name in SUITES


def suite(name: str, per_family: int | None = None) -> tuple[str, ...]:
    """The scenario names of a generated suite, family by family in turn (equal shares)."""
    seeds = list(SUITES[name])[: per_family or PER_FAMILY]
    return tuple(str(Name(f, s)) for s in seeds for f in FAMILIES)


def layout(name: str) -> Layout:
    n = parse(name)
    return FAMILIES[n.family](random.Random(f"layout:{n}"))


def episode_traffic(name: str, episode_seed: int) -> tuple[Layout, Traffic, random.Random]:
    lay = layout(name)
    rng = random.Random(f"traffic:{name}:{episode_seed}")
    return lay, draw(lay, rng), rng


def write_network(name: str, lay: Layout, folder: Path) -> Path:
    """``name``'s layout ``lay`` as netconvert input files in ``folder``/<family>_<seed>/;
    returns that folder."""
    n = parse(name)
    src = folder / f"{n.family}_{n.seed}"
    lay.write(src, src.name)
    return src


__all__ = [
    "FAMILIES",
    "SUITES",
    "Name",
    "Traffic",
    "episode_traffic",
    "is_generated",
    "layout",
    "parse",
    "routes_xml",
    "suite",
    "write_network",
]
