"""Render a `giveway eval --json` file as the Markdown tables of the README.

    python benchmarks/eval_table.py eval.json
"""

import json
import sys

COLUMNS = ("success_ratio", "collisions", "conflicts", "disturbances", "deadlocks", "unnecessary_stops",
           "mean_time_through_s")


def main(path: str) -> None:
    policies = json.load(open(path))["policies"]
    names = list(policies)
    scenarios = list(next(iter(policies.values()))["per_scenario"])
    print("| scenario | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for scenario in [*scenarios, "all"]:
        cells = []
        for name in names:
            row = policies[name] if scenario == "all" else policies[name]["per_scenario"][scenario]
            cells.append(" / ".join(_fmt(row[c]) for c in COLUMNS))
        label = f"**all {policies[names[0]]['episodes']}**" if scenario == "all" else scenario
        print(f"| {label} | " + " | ".join(cells) + " |")
    print()
    print("cells: success ratio / collisions / conflicts / disturbances / deadlocks / unnecessary stops / "
          "mean time through the area [s]")


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.3f}" if value <= 1.0 else f"{value:.1f}"
    return str(value)


if __name__ == "__main__":
    main(sys.argv[1])
