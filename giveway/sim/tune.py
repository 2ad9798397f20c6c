"""``giveway tune``: search the decider's and the FSM's parameters with Optuna on a training
suite, judged by giveway's own referee, and write the chosen ones as YAML the services load.

Two objectives, both recorded per trial: the success ratio (maximised) and the worst family's
mean time through over SUMO's own driver's on the same episodes (minimised). The chosen trial
is the one of Optuna's Pareto front with the highest success, then the lowest time ratio. The
first trial is always the services' defaults, so the result is never worse than them on train.
Scenarios of ``generated-test`` are refused: tune on train, report on test.
"""

import argparse
import json
import statistics
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from giveway.sim import generator, scenarios
from giveway.sim.closed_loop import MODELS
from giveway.sim.runner import family

SPACE = Path(__file__).with_name("tune.yaml")


@dataclass(frozen=True)
class Range:
    service: str
    name: str
    low: float
    high: float


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--suite", default="generated-train", help="what to tune on (default generated-train)")
    parser.add_argument("--per-family", type=int, default=5, help="scenarios per generated family (default 5)")
    parser.add_argument("--episodes", type=int, default=1, help="episodes per scenario (default 1)")
    parser.add_argument("--seed", type=int, default=1, help="base episode seed, as giveway eval's")
    parser.add_argument("--trials", type=int, default=20, help="Optuna trials, the defaults first (default 20)")
    parser.add_argument("--jobs", type=int, default=1, help="episodes side by side per trial (giveway eval --jobs)")
    parser.add_argument(
        "--ray", metavar="ADDRESS", help="each trial's episodes on a Ray cluster (giveway eval --ray)"
    )
    parser.add_argument("--noise", default="none", help="perception noise profile during tuning")
    parser.add_argument("--space", default=str(SPACE), help=f"the search space YAML (default {SPACE.name})")
    parser.add_argument("--storage", help="Optuna storage URL (e.g. sqlite:///tune.db) to resume a study")
    parser.add_argument("--sampler-seed", type=int, default=0, help="the TPE sampler's seed (default 0)")
    parser.add_argument(
        "--out", required=True, metavar="DIR", help="writes tuned.yaml, decider.yaml, fsm.yaml, trials.json"
    )
    parser.add_argument("--workdir", help="networks, routes and each trial's JSON (default DIR/work)")


def run(args: argparse.Namespace) -> int:
    try:
        import optuna
    except ImportError:
        print("giveway tune: needs Optuna: pip install 'giveway[tune]'", file=sys.stderr)
        return 2
    try:
        ranges = load_space(Path(args.space))
        names = training_names(args.suite, args.per_family)
    except (KeyError, ValueError, OSError) as exc:
        print(f"giveway tune: {exc.args[0] if exc.args else exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    work = Path(args.workdir or out / "work")
    work.mkdir(parents=True, exist_ok=True)
    print(f"tuning on {len(names)} scenarios x {args.episodes} episodes ({args.suite}), {args.trials} trials")
    baseline = _eval(args, work, "sumo", "sumo", None)
    if baseline is None:
        return 1
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        directions=["maximize", "minimize"],
        sampler=optuna.samplers.TPESampler(seed=args.sampler_seed),
        storage=args.storage,
        study_name=f"giveway-{args.suite}",
        load_if_exists=args.storage is not None,
    )
    study.enqueue_trial({f"{r.service}.{r.name}": _default(r) for r in ranges}, skip_if_exists=True)
    for _ in range(args.trials):
        trial = study.ask()
        chosen = {r: trial.suggest_float(f"{r.service}.{r.name}", r.low, r.high) for r in ranges}
        summary = _eval(args, work, "giveway", f"trial{trial.number}", sections(chosen))
        if summary is None:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            continue
        success, ratio = score(summary["policies"]["giveway"], baseline["policies"]["sumo"])
        trial.set_user_attr("per_family", summary["policies"]["giveway"].get("per_family", {}))
        study.tell(trial, [success, ratio])
        print(f"trial {trial.number}: success {success:.3f}, worst family time / SUMO's {ratio:.3f}")
    best = pick(study.best_trials)
    if best is None:
        print("giveway tune: no trial finished", file=sys.stderr)
        return 1
    write(out, best, ranges, args)
    _write_trials(out / "trials.json", study.trials)
    print(
        f"chosen: trial {best.number} (success {best.values[0]:.3f}, time ratio {best.values[1]:.3f})"
        f" -> {out / 'tuned.yaml'}"
    )
    return 0


def load_space(path: Path) -> list[Range]:
    data = yaml.safe_load(path.read_text()) or {}
    ranges = []
    for service, params in (data.get("parameters") or {}).items():
        if service not in MODELS:
            raise ValueError(f"{path}: unknown service {service!r} ({', '.join(MODELS)})")
        for name, r in params.items():
            low, high = float(r["low"]), float(r["high"])
            if not low < high:
                raise ValueError(f"{path}: {service}.{name}: low {low} must be below high {high}")
            ranges.append(Range(service, name, low, high))
    if not ranges:
        raise ValueError(f"{path}: no parameters to tune")
    return ranges


def training_names(suite: str, per_family: int | None) -> tuple[str, ...]:
    names = scenarios.names(suite, per_family)
    held = [n for n in names if ":" in n and generator.parse(n).split == "test"]
    if held or suite == "generated-test":
        raise ValueError(
            f"{suite} holds test scenarios ({', '.join(held[:3])}...): tune on generated-train, "
            "report on generated-test"
        )
    return names


def score(giveway: dict[str, Any], sumo: dict[str, Any]) -> tuple[float, float]:
    """(success ratio, the worst family's mean time through / SUMO's on the same episodes)."""
    sumo_t = {(e["scenario"], e["episode_seed"]): e["time_through_s"] for e in sumo["per_episode"]}
    ratios: dict[str, list[tuple[float, float]]] = {}
    for e in giveway["per_episode"]:
        base = sumo_t.get((e["scenario"], e["episode_seed"]))
        if e["time_through_s"] is not None and base:
            ratios.setdefault(family(e["scenario"]), []).append((e["time_through_s"], base))
    worst = max(
        (statistics.fmean(a for a, _ in v) / statistics.fmean(b for _, b in v) for v in ratios.values()),
        default=float("inf"),
    )
    return giveway["success_ratio"], worst


def pick(front: list) -> Any:
    """The Pareto front's trial with the highest success, then the lowest time ratio."""
    return min(front, key=lambda t: (-t.values[0], t.values[1], t.number), default=None)


def sections(chosen: dict[Range, float]) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for r, v in chosen.items():
        out.setdefault(r.service, {})[r.name] = round(v, 4)
    return out


def write(out: Path, best: Any, ranges: list[Range], args: argparse.Namespace) -> None:
    chosen = sections({r: best.params[f"{r.service}.{r.name}"] for r in ranges})
    header = (
        f"# chosen by giveway tune on {args.suite} (--per-family {args.per_family} --episodes {args.episodes}"
        f" --seed {args.seed} --noise {args.noise}): trial {best.number}, success {best.values[0]:.3f},"
        f" worst family time through / SUMO's {best.values[1]:.3f}\n"
    )
    out.mkdir(parents=True, exist_ok=True)
    (out / "tuned.yaml").write_text(header + "# giveway eval --pipeline-params tuned.yaml\n" + yaml.safe_dump(chosen))
    for service, params in chosen.items():
        (out / f"{service}.yaml").write_text(
            header + f"# giveway {service} serve --params {service}.yaml\n" + yaml.safe_dump(params)
        )


def _write_trials(path: Path, trials: list) -> None:
    rows = [
        {
            "number": t.number,
            "state": t.state.name,
            "params": t.params,
            "success_ratio": t.values[0] if t.values else None,
            "worst_family_time_ratio": t.values[1] if t.values else None,
            "per_family": t.user_attrs.get("per_family"),
        }
        for t in trials
    ]
    path.write_text(json.dumps(rows, indent=2))


def _default(r: Range) -> float:
    from giveway.runtime.params import load_params

    value = float(getattr(load_params(MODELS[r.service]), r.name))
    if not r.low <= value <= r.high:
        raise ValueError(f"{r.service}.{r.name}: its default {value} is outside [{r.low}, {r.high}]")
    return value


def _eval(args: argparse.Namespace, work: Path, policy: str, tag: str, params: dict | None) -> dict | None:
    """One ``giveway eval`` of ``policy`` on the training episodes; its JSON, or None after
    saying why on stderr."""
    out = work / f"{tag}.json"
    argv = [
        sys.executable,
        "-m",
        "giveway.cli",
        "eval",
        "--suite",
        args.suite,
        "--episodes",
        str(args.episodes),
        "--seed",
        str(args.seed),
        "--policy",
        policy,
        "--jobs",
        str(args.jobs),
        "--noise",
        args.noise,
        "--json",
        str(out),
        "--workdir",
        str(work / "nets"),
    ]
    if args.per_family:
        argv += ["--per-family", str(args.per_family)]
    if args.ray:
        argv += ["--ray", args.ray]
    if params is not None:
        file = work / f"{tag}.yaml"
        file.write_text(yaml.safe_dump(params))
        argv += ["--pipeline-params", str(file)]
    done = subprocess.run(argv, capture_output=True, text=True)
    if done.returncode != 0 or not out.is_file():
        print(
            f"giveway tune: {tag}: giveway eval failed (rc {done.returncode}): {done.stderr.strip()[-2000:]}",
            file=sys.stderr,
        )
        return None
    return json.loads(out.read_text())
