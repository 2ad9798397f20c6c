"""``giveway eval``: every policy on the same episodes of a suite or your network, judged."""

import argparse
import contextlib
import json
import sys
import tempfile
import threading
from pathlib import Path

from giveway.runtime.cli_args import add_params_arguments
from giveway.runtime.config import RuntimeConfig
from giveway.runtime.params import ParamsError
from giveway.sim import params as sim_params
from giveway.sim import scenarios
from giveway.sim.episode import POLICIES
from giveway.sim.record import decision_line, jsonl_paths, mcap_paths, recorded
from giveway.sim.runner import report, run_policy, summarize


def add_arguments(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group()
    src.add_argument(
        "--suite", default=None, help="suite or scenario name, or several comma-separated (default: standard)"
    )
    src.add_argument("--net", help="your SUMO .net.xml (with --routes and --ego)")
    parser.add_argument("--routes", help="routes file defining the traffic and the ego vehicle")
    parser.add_argument("--ego", default="ego", help="ego's vehicle id in --routes (default ego)")
    parser.add_argument("--episodes", type=int, default=5, help="episodes per scenario (default 5)")
    parser.add_argument(
        "--per-family",
        type=int,
        metavar="N",
        help="of a generated suite, only the first N scenarios of every family (default: all)",
    )
    parser.add_argument("--seed", type=int, default=1, help="base seed: episode k uses seed*1000+k")
    parser.add_argument(
        "--policy",
        default="never-yield,always-stop,sumo",
        help=f"comma-separated, of {', '.join(POLICIES)}",
    )
    parser.add_argument("--noise", default="none", help="perception noise profile from sim.yaml")
    parser.add_argument("--json", dest="json_out", required=True, help="write the results here")
    parser.add_argument(
        "--keep-sumo-output",
        metavar="DIR",
        help="keep SUMO's ssm/collision/tripinfo XML per episode",
    )
    parser.add_argument("--report", metavar="DIR", help="write report.md and eval.png here")
    parser.add_argument(
        "--workdir", help="where networks and routes are built (default: a temporary folder)"
    )
    parser.add_argument(
        "--pipeline-set",
        action="append",
        default=[],
        metavar="SERVICE:KEY=VALUE",
        help="a parameter of one of the giveway policy's services (prediction, decider, fsm), "
        "e.g. decider:follow_time_threshold=2.0; after the closed loop's own settings; repeatable",
    )
    parser.add_argument(
        "--pipeline-params",
        metavar="FILE",
        help="a YAML with a section per service (prediction, decider, fsm), e.g. the one "
        "`giveway tune` writes; before --pipeline-set",
    )
    parser.add_argument(
        "--decisions",
        metavar="FILE",
        help="write every YieldDecision of the giveway policy here, one JSON line each, "
        "with its scenario and episode seed",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=1,
        metavar="N",
        help="episodes run side by side, each worker with a pipeline of its own; the JSON is "
        "the serial run's (default 1: one pipeline, episodes one after the other)",
    )
    parser.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run the --jobs workers as actors of the Ray cluster at ADDRESS (ray.init's address:"
        " auto, ray://HOST:10001, HOST:6379) or of a Ray instance started for the run ('local');"
        " extra 'ray'; every node needs giveway and SUMO. The JSON is the serial run's",
    )
    parser.add_argument(
        "--record",
        metavar="FILE",
        action="append",
        default=[],
        help="FILE.jsonl: as --decisions; FILE.mcap: every stream of the giveway policy's episodes "
        "as it was on the wire (giveway record, giveway play); repeatable",
    )
    add_params_arguments(parser, str(sim_params.DEFAULT_PARAMS))


def episode_list(args: argparse.Namespace, workdir: Path) -> list:
    seeds = [args.seed * 1000 + k for k in range(args.episodes)]
    if args.net:
        if not args.routes:
            raise ValueError("--net needs --routes (and --ego when ego's id is not 'ego')")
        return [scenarios.from_files(args.net, args.routes, args.ego, workdir, s) for s in seeds]
    return [
        scenarios.build(name, workdir, s)
        for name in scenarios.names(args.suite or "standard", args.per_family)
        for s in seeds
    ]


def run(args: argparse.Namespace) -> int:
    policies = [p.strip() for p in args.policy.split(",") if p.strip()]
    checked = _checked_inputs(args, policies)
    if checked is None:
        return 2
    params, settings = checked
    with tempfile.TemporaryDirectory(prefix="giveway-eval-") as tmp:
        workdir = Path(args.workdir or tmp)
        outdir = Path(args.keep_sumo_output) if args.keep_sumo_output else workdir / "sumo"
        outdir.mkdir(parents=True, exist_ok=True)
        try:
            episodes = episode_list(args, workdir)
        except (KeyError, ValueError, FileNotFoundError, RuntimeError) as exc:
            print(f"giveway eval: {exc}", file=sys.stderr)
            return 2
        summary = _run_policies(
            policies, episodes, params=params, outdir=outdir, workdir=workdir, args=args, settings=settings
        )
        if summary is None:
            return 1
        Path(args.json_out).write_text(json.dumps(summary, indent=2))
        if args.report:
            report(summary, Path(args.report))
            if "giveway" in policies:
                _episode_figures(Path(_mcaps(args)[0]), episodes, summary, params, Path(args.report))
    for name, p in summary["policies"].items():
        print(
            f"{name:12s} episodes={p['episodes']} success={p['success_ratio']:.3f} collisions={p['collisions']} "
            f"conflicts={p['conflicts']} disturbances={p['disturbances']} deadlocks={p['deadlocks']} "
            f"unnecessary_stops={p['unnecessary_stops']} mean_time_through={p['mean_time_through_s']}"
        )
    return 0


def _checked_inputs(args: argparse.Namespace, policies: list[str]):
    """(sim parameters, service settings) from the arguments, or None after saying on
    stderr what is wrong with them."""
    unknown = [p for p in policies if p not in POLICIES]
    if unknown or args.episodes < 1 or args.jobs < 1:
        print(
            f"giveway eval: unknown policy {unknown} (known: {', '.join(POLICIES)})"
            " or --episodes < 1 or --jobs < 1",
            file=sys.stderr,
        )
        return None
    try:
        params = sim_params.load(args.params, args.overrides)
    except ParamsError as exc:
        print(f"giveway eval: {exc}", file=sys.stderr)
        return None
    try:
        settings = pipeline_settings(
            [*pipeline_file(args.pipeline_params), *args.pipeline_set],
            perception_latency=params.noise_profile(args.noise).latency,
        )
    except (ValueError, OSError) as exc:
        print(f"giveway eval: {exc}", file=sys.stderr)
        return None
    return params, settings


def _run_policies(policies, episodes, *, params, outdir, workdir, args, settings) -> dict | None:
    """Every policy on the episodes under a progress bar: the eval JSON's summary, or None
    after saying on stderr why a policy could not run."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    summary: dict = {"policies": {}}
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("{task.fields[last]}"),
    ) as progress:
        for policy in policies:
            task = progress.add_task(f"{policy:12s}", total=len(episodes), last="")

            def done(r, task=task) -> None:
                progress.update(
                    task,
                    advance=1,
                    last=f"{r.scenario}-{r.episode_seed}: {'ok' if r.success else 'FAIL'}",
                )

            try:
                results = _run_one(
                    policy,
                    episodes,
                    params=params,
                    outdir=outdir,
                    workdir=workdir,
                    noise=args.noise,
                    done=done,
                    settings=settings,
                    decisions_path=args.decisions or next(iter(jsonl_paths(args.record)), None),
                    mcap=_mcaps(args) if policy == "giveway" else [],
                    jobs=args.jobs,
                    ray=args.ray,
                )
            except (RuntimeError, FileNotFoundError) as exc:
                progress.stop()
                print(f"giveway eval: policy {policy}: {exc}", file=sys.stderr)
                return None
            summary["policies"][policy] = summarize(results)
    return summary


def pipeline_file(path: str | None) -> list[str]:
    """``SERVICE:KEY=VALUE`` items of a YAML with a section per service (nested keys dotted)."""
    if path is None:
        return []
    import yaml

    data = yaml.safe_load(Path(path).read_text()) or {}
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ValueError(f"--pipeline-params {path}: expected a section per service, e.g. decider: {{KEY: VALUE}}")

    def items(prefix: str, d: dict) -> list[str]:
        out = []
        for k, v in d.items():
            out += items(f"{prefix}{k}.", v) if isinstance(v, dict) else [f"{prefix}{k}={json.dumps(v)}"]
        return out

    return [f"{service}:{item}" for service, section in data.items() for item in items("", section)]


def pipeline_settings(overrides: list[str], *, perception_latency: float = 0.0) -> dict[str, tuple[str, ...]]:
    """The closed loop's service settings (closed_loop.yaml; the decider told the noise
    profile's ``perception_latency`` [s]) with ``SERVICE:KEY=VALUE`` overrides appended (the
    services apply their ``--set`` flags in order: the last one wins)."""
    from giveway.sim import closed_loop
    from giveway.sim.stack import SERVICES

    names = [name for name, _ in SERVICES]
    settings = closed_loop.load().flags(perception_latency=perception_latency)
    for item in overrides:
        service, sep, assignment = item.partition(":")
        if not sep or "=" not in assignment or service not in names:
            raise ValueError(
                f"--pipeline-set {item!r}: expected SERVICE:KEY=VALUE with SERVICE one of {', '.join(names)}"
            )
        settings[service] = (*settings.get(service, ()), "--set", assignment)
    return settings


class DecisionLog:
    """Every YieldDecision as one JSON line (giveway.sim.record.decision_line), tagged with
    the episode that runs when it arrives: into the file ``path``, or kept for ``take``."""

    def __init__(self, path: Path | None = None) -> None:
        self._file = path.open("w") if path is not None else None
        self._kept: list[str] = []
        self._lock = threading.Lock()
        self.episode = None

    def started(self, episode) -> None:
        with self._lock:
            self.episode = episode

    def __call__(self, msg) -> None:
        line = json.dumps(decision_line(msg, self.episode))
        with self._lock:
            if self._file is not None:
                self._file.write(line + "\n")
            else:
                self._kept.append(line)

    def take(self) -> list[str]:
        """The lines kept since the last ``take`` (none with a file)."""
        with self._lock:
            lines, self._kept = self._kept, []
        return lines

    def close(self) -> None:
        with self._lock:
            if self._file is not None:
                self._file.close()


def _run_one(policy, episodes, *, params, outdir, workdir, noise, done, settings, decisions_path, jobs=1,
             mcap=(), ray=None):
    if ray is not None or jobs > 1:
        if mcap:
            raise RuntimeError("--record FILE.mcap records the one pipeline of --jobs 1 without --ray")
        from giveway.sim.workers import Job

        job = Job.of(policy, episodes, params=params, outdir=outdir, workdir=workdir, noise=noise, settings=settings,
                     decisions=decisions_path is not None)
        if ray is not None:
            from giveway.sim.ray_workers import run_on_ray

            return run_on_ray(ray, job, jobs, done=done, decisions_path=decisions_path)
        from giveway.sim.workers import run_parallel

        return run_parallel(job, jobs, done=done, decisions_path=decisions_path)
    if policy != "giveway":
        return run_policy(policy, episodes, params, outdir, noise=noise, on_result=done)
    from giveway.sim.pipeline import PipelineLink
    from giveway.sim.stack import Stack

    log = DecisionLog(Path(decisions_path)) if decisions_path else None
    with Stack(workdir / "logs", settings=settings) as stack, contextlib.ExitStack() as recording:
        stack.start(episodes[0].net)
        for path in mcap:
            recording.enter_context(recorded(path, RuntimeConfig(connect=[stack.endpoint]), _tell))
        link = PipelineLink(RuntimeConfig(connect=[stack.endpoint]), on_decision=log)
        try:
            return run_policy(
                policy,
                episodes,
                params,
                outdir,
                stack=stack,
                link=link,
                noise=noise,
                on_result=done,
                on_start=log.started if log is not None else None,
            )
        finally:
            link.close()
            if log is not None:
                log.close()


def _mcaps(args: argparse.Namespace) -> list[str]:
    """The .mcap files the giveway policy's episodes go into: --record's, or with --report
    and none, DIR/giveway.mcap (the episodes' figures are drawn from it)."""
    paths = mcap_paths(args.record)
    return paths or ([str(Path(args.report) / "giveway.mcap")] if args.report else [])


def _episode_figures(mcap: Path, episodes: list, summary: dict, params, outdir: Path) -> None:
    """The explaining figure of every giveway episode: DIR/episodes/<scenario>-<seed>.png."""
    from giveway.record.report import episode_figures
    from giveway.sim.runner import stamp_bases
    from giveway.sim.warmup import WARMUP_LEAD
    results = summary["policies"]["giveway"]["per_episode"]
    titles = [f"{r['scenario']} episode {r['episode_seed']}: {'success' if r['success'] else 'FAILED'}"
              for r in results]
    outs = [outdir / "episodes" / f"{sc.stem}-{sc.episode_seed}.png" for sc in episodes]
    t0s = [b + WARMUP_LEAD for b in stamp_bases(len(episodes), params.bridge)]
    drawn = episode_figures(mcap, outs, titles=titles, t0s=t0s)
    _tell(f"explaining figures of {len(drawn)} episodes in {outdir / 'episodes'}")


def _tell(line: str) -> None:
    print(line, file=sys.stderr, flush=True)
