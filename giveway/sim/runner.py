"""Runs episodes for policies and aggregates the referee's verdicts into the eval JSON."""

import statistics
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from giveway.sim.episode import Episode
from giveway.sim.params import BridgeParams, SimParams
from giveway.sim.pipeline import PipelineLink
from giveway.sim.results import Result
from giveway.sim.scenarios import Scenario
from giveway.sim.stack import Stack


def run_policy(
    policy: str,
    scenarios: Iterable[Scenario],
    params: SimParams,
    outdir: Path,
    *,
    stack: Stack | None = None,
    link: PipelineLink | None = None,
    noise: str = "none",
    clock: str = "lockstep",
    stamp_offset: float = 0.0,
    on_result: Callable[[Result], None] | None = None,
    on_start: Callable[[Episode], None] | None = None,
) -> list[Result]:
    """Episodes in order; for ``giveway`` the map service follows the scenario's network.
    Episode k's pipeline time starts at ``stamp_bases(...)[k]``."""
    results = []
    scenarios = list(scenarios)
    for sc, stamp in zip(scenarios, stamp_bases(len(scenarios), params.bridge, stamp_offset), strict=True):
        if policy == "giveway":
            assert stack is not None and link is not None
            if stack.map_net != sc.net:
                link.forget_map()
                stack.serve_map(sc.net)
            dead = stack.dead()
            if dead:
                raise RuntimeError(f"pipeline processes died: {', '.join(dead)}")
        health = stack.dead if stack is not None else None
        episode = Episode(
            sc,
            policy,
            params,
            outdir,
            link=link,
            clock=clock,
            noise=noise,
            stamp_base=stamp,
            health=health,
        )
        if on_start is not None:
            on_start(episode)
        result = episode.run()
        results.append(result)
        if on_result is not None:
            on_result(result)
    return results


def stamp_bases(n: int, bridge: BridgeParams, offset: float = 0.0) -> list[float]:
    """[s] where the pipeline time of each of ``n`` episodes run in order on one bus starts:
    each one an episode's length, 300 s and ``stamp_gap`` after the one before, so pipeline
    time only moves forward. Summed one episode after the other, as a serial run always
    did: a parallel run gives every episode the very same float."""
    bases, stamp = [], offset
    for _ in range(n):
        bases.append(stamp)
        stamp += bridge.max_episode_s + 300.0 + bridge.stamp_gap
    return bases


def summarize(results: list[Result]) -> dict[str, Any]:
    def block(rs: list[Result]) -> dict[str, Any]:
        times = [r.time_through_s for r in rs if r.time_through_s is not None]
        return {
            "episodes": len(rs),
            "success_ratio": (sum(r.success for r in rs) / len(rs)) if rs else 0.0,
            "collisions": sum(r.collision for r in rs),
            "conflicts": sum(r.conflicts for r in rs),
            "disturbances": sum(r.disturbances for r in rs),
            "deadlocks": sum(r.deadlock for r in rs),
            "unnecessary_stops": sum(r.unnecessary_stops for r in rs),
            "mean_time_through_s": statistics.fmean(times) if times else None,
            "stale_steps": sum(r.stale_steps for r in rs),
        }

    out = block(results)
    names = list(dict.fromkeys(r.scenario for r in results))
    out["per_scenario"] = {n: block([r for r in results if r.scenario == n]) for n in names}
    families = list(dict.fromkeys(family(n) for n in names if ":" in n))
    if families:
        out["per_family"] = {f: block([r for r in results if family(r.scenario) == f]) for f in families}
    out["per_episode"] = [r.verdict() for r in results]
    return out


def family(scenario: str) -> str:
    """A generated scenario's family (``roundabout:17`` → roundabout); others are their own."""
    return scenario.partition(":")[0]


REPORT_COLUMNS = [
    "episodes",
    "success_ratio",
    "collisions",
    "conflicts",
    "disturbances",
    "deadlocks",
    "unnecessary_stops",
    "mean_time_through_s",
]


def report(summary: dict[str, Any], outdir: Path) -> Path:
    """Markdown table per scenario (per family for generated suites) and policy, plus a
    success and time-through bar chart."""
    outdir.mkdir(parents=True, exist_ok=True)
    policies = summary["policies"]
    groups = {name: _groups(p) for name, p in policies.items()}
    scen = list(dict.fromkeys(s for g in groups.values() for s in g))
    lines = ["# giveway eval report", "", *_report_tables(policies, groups, scen)]
    _report_chart(groups, scen, outdir / "eval.png")
    lines.append("![success and time through](eval.png)")
    path = outdir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _groups(p: dict[str, Any]) -> dict[str, Any]:
    """The blocks a report shows: generated scenarios by family, the others by name."""
    if "per_family" not in p:
        return p["per_scenario"]
    return {**p["per_family"], **{s: v for s, v in p["per_scenario"].items() if ":" not in s}}


def _report_tables(
    policies: dict[str, Any], groups: dict[str, dict[str, Any]], scen: list[str]
) -> list[str]:
    """One Markdown table per scenario and one for all, a row per policy."""
    cols = REPORT_COLUMNS
    lines: list[str] = []
    for s in [*scen, "all"]:
        lines += [
            f"## {s}",
            "",
            "| policy | " + " | ".join(cols) + " |",
            "|---" * (len(cols) + 1) + "|",
        ]
        for name, p in policies.items():
            row = p if s == "all" else groups[name].get(s)
            if row is None:
                continue
            cells = [f"{row[c]:.3f}" if isinstance(row[c], float) else str(row[c]) for c in cols]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def _report_chart(groups: dict[str, dict[str, Any]], scen: list[str], png: Path) -> None:
    """Success ratio and mean time through per scenario, a bar per policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    width = 0.8 / max(1, len(groups))
    for i, (name, g) in enumerate(groups.items()):
        xs = [j + i * width for j in range(len(scen))]
        axes[0].bar(
            xs,
            [g.get(s, {}).get("success_ratio", 0.0) for s in scen],
            width,
            label=name,
        )
        axes[1].bar(
            xs,
            [g.get(s, {}).get("mean_time_through_s") or 0.0 for s in scen],
            width,
            label=name,
        )
    for ax, title in zip(axes, ("success ratio", "mean time through [s]"), strict=True):
        ax.set_xticks([j + 0.4 - width / 2 for j in range(len(scen))], scen, rotation=30)
        ax.set_title(title)
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
