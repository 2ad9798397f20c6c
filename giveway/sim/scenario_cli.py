"""``giveway scenario``: list a suite's scenarios, show one (what was drawn, a drawing)."""

import argparse
import sys
import tempfile
from pathlib import Path

import yaml

from giveway.sim import generator, scenarios


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    ls = sub.add_parser("list", help="the scenario names of a suite")
    ls.add_argument("suite", help="standard, generated-train, generated-test")
    ls.add_argument("--per-family", type=int, help="the first N of every generated family")
    show = sub.add_parser("show", help="build one scenario, print what it drew, draw it")
    show.add_argument("name", help="a suite scenario (roundabout) or a generated one (roundabout:17)")
    show.add_argument("--episode-seed", type=int, default=1000, help="whose traffic to print (default 1000)")
    show.add_argument("--png", help="draw the network, ego's route and the streams here")
    show.add_argument("--workdir", help="keep the network and routes here (default: a temporary folder)")


def run(args: argparse.Namespace) -> int:
    try:
        if args.action == "list":
            print("\n".join(scenarios.names(args.suite, args.per_family)))
            return 0
        return _show(args)
    except (KeyError, ValueError, RuntimeError, FileNotFoundError) as exc:
        print(f"giveway scenario: {exc.args[0] if exc.args else exc}", file=sys.stderr)
        return 2


def _show(args: argparse.Namespace) -> int:
    with tempfile.TemporaryDirectory(prefix="giveway-scenario-") as tmp:
        sc = scenarios.build(args.name, Path(args.workdir or tmp), args.episode_seed)
        info = {"scenario": sc.name, "net": str(sc.net), "episode_seed": sc.episode_seed}
        if generator.is_generated(sc.name):
            lay, traffic, _ = generator.episode_traffic(sc.name, sc.episode_seed)
            info |= {
                "split": generator.parse(sc.name).split,
                "family": lay.family,
                "drawn": lay.drawn,
                "ego_route": list(lay.ego_edges),
                "traffic": {
                    "priority_flow_veh_h": round(traffic.density, 1),
                    "mix": {v[0]: round(s, 3) for v, s in zip(generator.traffic.VEHICLES, traffic.mix, strict=True)},
                    "sigma": round(traffic.sigma, 3),
                    "impatience": round(traffic.impatience, 3),
                    "speed_factor": [round(x, 3) for x in traffic.speed_factor],
                },
            }
        info["ego_depart_s"] = round(sc.ego_depart, 1)
        print(yaml.safe_dump(info, sort_keys=False).rstrip())
        if args.png:
            _draw(sc, Path(args.png))
            print(f"drawn: {args.png}")
    return 0


def _draw(sc: scenarios.Scenario, png: Path) -> None:
    import xml.etree.ElementTree as ET

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import sumolib

    net = sumolib.net.readNet(str(sc.net), withInternal=True)
    fig, ax = plt.subplots(figsize=(8, 8), dpi=100)
    for edge in net.getEdges(withInternal=True):
        for lane in edge.getLanes():
            xs, ys = zip(*lane.getShape(), strict=True)
            ax.plot(xs, ys, color="0.75", lw=1.0 if edge.getID().startswith(":") else 3.0, zorder=1)
    routes = ET.parse(sc.routes).getroot()
    seen: set[str] = set()
    for v in routes.iter("vehicle"):
        edges = v.find("route").get("edges")
        ego = v.get("id") == sc.ego_id
        if edges in seen and not ego:
            continue
        seen.add(edges)
        pts = [p for e in edges.split() for p in net.getEdge(e).getLane(0).getShape()]
        xs, ys = zip(*pts, strict=True)
        ax.plot(
            xs,
            ys,
            color="tab:red" if ego else "tab:orange",
            lw=2.0 if ego else 0.7,
            alpha=1.0 if ego else 0.6,
            zorder=3 if ego else 2,
            label="ego" if ego else None,
        )
    ax.set_title(f"{sc.name}: ego (red), priority streams (orange)")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
