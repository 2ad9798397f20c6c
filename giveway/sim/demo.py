"""``giveway demo``: the whole system on the default roundabout, one lockstep episode.

Starts a router, the four services and the SUMO bridge's pipeline link as separate
processes talking over Zenoh, prints each decision and state change as it happens,
ends with the referee's verdict and writes a bird's-eye PNG to the current folder.
"""

import argparse
import contextlib
import json
import sys
import tempfile
import time
from pathlib import Path

from giveway.runtime.config import RuntimeConfig
from giveway.sim import closed_loop, scenarios
from giveway.sim import params as sim_params
from giveway.sim.bridge_cli import decision_printer, verdict_line
from giveway.sim.episode import Episode
from giveway.sim.record import decision_line, jsonl_paths, mcap_paths, recorded
from giveway.sim.results import Trace
from giveway.sim.stack import Stack


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scenario", default="roundabout", help=f"one of {', '.join(scenarios.available())}"
    )
    parser.add_argument(
        "--episode", type=int, default=2, help="episode index (default 2: 300 veh/h)"
    )
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--noise", default="none", help="perception noise profile from sim.yaml")
    parser.add_argument(
        "--png", default="giveway-demo.png", help="bird's-eye plot (default ./giveway-demo.png)"
    )
    parser.add_argument("--logs", help="keep the services' logs here (default: temporary)")
    parser.add_argument(
        "--record",
        metavar="FILE",
        action="append",
        default=[],
        help="FILE.jsonl: every YieldDecision (with its agent verdicts), one JSON object per line; "
        "FILE.mcap: every stream of the vehicle as it was on the wire (giveway record); repeatable",
    )


    parser.add_argument(
        "--report",
        metavar="DIR",
        help="write the episode's explaining figure here (DIR/<scenario>-<episode>.png: bird's-eye view "
        "and timeline), from the .mcap --record or DIR/<scenario>-<episode>.mcap",
    )
    parser.add_argument(
        "--foxglove",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="in a .mcap --record, also the viewer channels (giveway.record.visual; default on)",
    )


def run(args: argparse.Namespace) -> int:
    from giveway.sim.plot import birdseye

    params = sim_params.load()
    try:
        latency = params.noise_profile(args.noise).latency
    except ValueError as exc:
        print(f"giveway demo: {exc}", file=sys.stderr)
        return 2
    started = time.monotonic()

    def emit(msg: str) -> None:
        print(msg, flush=True)

    with tempfile.TemporaryDirectory(prefix="giveway-demo-") as tmp:
        work = Path(tmp)
        sc = scenarios.build(args.scenario, work, args.seed * 1000 + args.episode)
        logs = Path(args.logs) if args.logs else work / "logs"
        emit(
            f"scenario {sc.name} episode {sc.episode_seed}: priority flow {sc.density} veh/h, "
            f"ego departs at {sc.ego_depart:.1f} s"
        )
        settings = closed_loop.load().flags(perception_latency=latency)
        with Stack(logs, settings=settings) as stack, contextlib.ExitStack() as recording:
            endpoint = stack.start(sc.net)
            emit(f"router on {endpoint}; started map, prediction, decider, fsm (logs in {logs})")
            for path in _mcaps(args, sc):
                recording.enter_context(recorded(path, RuntimeConfig(connect=[endpoint]), emit, foxglove=args.foxglove))
            ran = _run_episode(sc, params, stack=stack, endpoint=endpoint, work=work, args=args, emit=emit)
            if ran is None:
                return 1
            episode, result, trace = ran
            dead = stack.dead()
        if dead:
            emit(f"warning: these processes died during the episode: {', '.join(dead)}")
        png = birdseye(sc.net, trace, result, Path(args.png))
    if args.report:
        from giveway.record.report import episode_figure

        figure = Path(args.report) / f"{sc.stem}-{sc.episode_seed}.png"
        title = f"{sc.name} episode {sc.episode_seed}: {'success' if result.success else 'FAILED'}"
        emit(f"explaining figure: {episode_figure(Path(_mcaps(args, sc)[0]), figure, title=title).resolve()}")
    emit(verdict_line(result))
    waits = sorted(episode.answer_wall)
    if waits:
        emit(
            f"pipeline round trip per step: median {1000 * waits[len(waits) // 2]:.1f} ms, "
            f"max {1000 * waits[-1]:.1f} ms over {len(waits)} steps"
        )
    emit(f"bird's-eye plot: {png.resolve()}  ({time.monotonic() - started:.1f} s in all)")
    return 0 if not dead else 1


def _mcaps(args: argparse.Namespace, sc) -> list[str]:
    """The .mcap files to record: those of --record, or with --report and none, one in DIR."""
    paths = mcap_paths(args.record)
    if args.report and not paths:
        paths = [str(Path(args.report) / f"{sc.stem}-{sc.episode_seed}.mcap")]
    return paths


def _run_episode(sc, params, *, stack: Stack, endpoint: str, work: Path, args: argparse.Namespace, emit):
    """The giveway episode against the stack's pipeline, printing its decisions (and recording
    them with ``--record``): (episode, result, trace), or None once it said why it failed."""
    from giveway.sim.pipeline import PipelineLink

    episodes: list[Episode] = []
    printer = decision_printer(
        emit, lambda: episodes[0] if episodes else None
    )
    with contextlib.ExitStack() as files:
        on_decision = printer
        for path in jsonl_paths(args.record):
            record = files.enter_context(Path(path).open("w"))
            on_decision = _recording(on_decision, record, lambda: episodes[0] if episodes else None)
        link = PipelineLink(RuntimeConfig(connect=[endpoint]), on_decision=on_decision)
        trace = Trace()
        try:
            episodes.append(
                Episode(
                    sc,
                    "giveway",
                    params,
                    work,
                    link=link,
                    noise=args.noise,
                    on_event=emit,
                    trace=trace,
                    health=stack.dead,
                )
            )
            result = episodes[0].run()
        except RuntimeError as exc:
            emit(f"giveway demo: {exc}")
            _show_dead_logs(stack, emit)
            return None
        finally:
            link.close()
    return episodes[0], result, trace


def _show_dead_logs(stack: Stack, emit) -> None:
    """The last lines of the log of every service that died."""
    for name in ("prediction", "decider", "fsm", "map"):
        log = stack.logdir / f"{name}.log"
        if log.is_file() and any(name in d for d in stack.dead()):
            emit(
                f"--- last lines of {log} ---\n"
                + "\n".join(log.read_text().splitlines()[-8:])
            )


def _recording(printer, record, episode):
    """The printer (or the chain before), and each decision as one JSON line
    (giveway.sim.record.decision_line)."""

    def on_decision(msg) -> None:
        printer(msg)
        record.write(json.dumps(decision_line(msg, episode())) + "\n")

    return on_decision
