"""Render `giveway eval --json` files as the Markdown tables of the README and docs/results.

    python benchmarks/eval_table.py eval.json
    python benchmarks/eval_table.py test_baselines.json test_giveway.json test_mild.json:mild --time-ratio sumo

Several files are put side by side (the same episodes in each); ``FILE:LABEL`` names its
policies ``<policy> LABEL``. Generated suites are shown per family. ``--time-ratio P`` adds
a table of each policy's mean time through over P's, on the episodes where both got through.
"""

import json
import sys

COLUMNS = ("success_ratio", "collisions", "conflicts", "disturbances", "deadlocks", "unnecessary_stops",
           "mean_time_through_s")


def load(args: list[str]) -> dict:
    policies: dict = {}
    for arg in args:
        path, _, label = arg.partition(":")
        for name, p in json.load(open(path))["policies"].items():
            policies[f"{name} {label}" if label else name] = p
    return policies


def groups(p: dict) -> dict:
    if "per_family" in p:
        return p["per_family"]
    return p["per_scenario"]


def main(args: list[str]) -> None:
    base = None
    if "--time-ratio" in args:
        i = args.index("--time-ratio")
        base, args = args[i + 1], args[:i] + args[i + 2 :]
    policies = load(args)
    names = list(policies)
    rows = list(dict.fromkeys(g for p in policies.values() for g in groups(p)))
    head = "family" if "per_family" in policies[names[0]] else "scenario"
    print(f"| {head} | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for row in [*rows, "all"]:
        cells = []
        for name in names:
            block = policies[name] if row == "all" else groups(policies[name]).get(row)
            cells.append(" / ".join(_fmt(block[c]) for c in COLUMNS) if block else "-")
        label = f"**all {policies[names[0]]['episodes']}**" if row == "all" else row
        print(f"| {label} | " + " | ".join(cells) + " |")
    print()
    print("cells: success ratio / collisions / conflicts / disturbances / deadlocks / unnecessary stops / "
          "mean time through the area [s]")
    if base is not None:
        time_ratios(policies, base, rows)


def time_ratios(policies: dict, base: str, rows: list[str]) -> None:
    """Per group, each policy's mean time through over ``base``'s on the same episodes."""
    key = "scenario"
    base_t = {(e[key], e["episode_seed"]): e["time_through_s"] for e in policies[base]["per_episode"]}
    others = [n for n in policies if n != base]
    print()
    print(f"| mean time through / {base}'s | " + " | ".join(others) + " |")
    print("|---|" + "---|" * len(others))
    for row in [*rows, "all"]:
        cells = []
        for name in others:
            pairs = [
                (e["time_through_s"], base_t.get((e[key], e["episode_seed"])))
                for e in policies[name]["per_episode"]
                if row == "all" or e[key] == row or e[key].partition(":")[0] == row
            ]
            pairs = [(a, b) for a, b in pairs if a is not None and b]
            cells.append(f"{sum(a for a, _ in pairs) / sum(b for _, b in pairs):.2f}" if pairs else "-")
        print(f"| {row} | " + " | ".join(cells) + " |")


def _fmt(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3f}" if value <= 1.0 else f"{value:.1f}"
    return str(value)


if __name__ == "__main__":
    main(sys.argv[1:])
