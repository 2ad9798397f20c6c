"""Render `giveway eval --json` files as the Markdown tables of the README and docs/results.

    python benchmarks/eval_table.py eval.json
    python benchmarks/eval_table.py test_baselines.json test_giveway.json test_mild.json:mild

Several files are put side by side (the same episodes in each); ``FILE:LABEL`` names its
policies ``<policy> LABEL``. Generated suites are shown per family.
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


def _fmt(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3f}" if value <= 1.0 else f"{value:.1f}"
    return str(value)


if __name__ == "__main__":
    main(sys.argv[1:])
