"""``giveway bridge``: ONE episode in SUMO against whatever pipeline is on the bus.

The bridge stands where perception, localisation and the controller stand on a car:
it publishes ego/state, ego/route (latched, on change) and perception/objects every
step and drives ego with the FSM's behavior/state. Exit 0 when the episode ran.
"""

import argparse
import contextlib
import json
import math
import sys
import tempfile
from pathlib import Path

from giveway.runtime.cli_args import add_params_arguments, add_runtime_arguments, runtime_from_args
from giveway.runtime.params import ParamsError
from giveway.sim import params as sim_params
from giveway.sim import scenarios
from giveway.sim.episode import POLICIES, Episode
from giveway.sim.record import decision_line, jsonl_paths, mcap_paths, recorded
from giveway.sim.warmup import WARMUP_LEAD

# [s] how long the bridge listens for the running pipeline's time before its first frame
# (the FSM states it at 10 Hz; a second is enough on a loaded machine)
PIPELINE_TIME_WAIT_S = 1.5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--scenario", help=f"suite scenario: {', '.join(scenarios.available())}")
    src.add_argument("--net", help="SUMO .net.xml (with --routes and --ego)")
    parser.add_argument("--routes", help="routes file with the traffic and the ego vehicle")
    parser.add_argument("--ego", default="ego", help="ego's vehicle id (default ego)")
    parser.add_argument("--episode", type=int, default=0, help="episode index (default 0)")
    parser.add_argument(
        "--seed", type=int, default=1, help="base seed: the episode seed is seed*1000+episode"
    )
    parser.add_argument("--clock", choices=["lockstep", "realtime"], default="lockstep")
    parser.add_argument("--noise", default="none", help="perception noise profile from sim.yaml")
    parser.add_argument(
        "--policy",
        default="giveway",
        choices=POLICIES,
        help="giveway drives ego by the pipeline; the others need no pipeline",
    )
    parser.add_argument("--json", dest="json_out", help="write {success, verdict} here")
    parser.add_argument(
        "--workdir", help="where the network and routes are built (default: temporary)"
    )
    parser.add_argument(
        "--keep-sumo-output", metavar="DIR", help="keep SUMO's ssm/collision/tripinfo XML here"
    )
    parser.add_argument("--quiet", action="store_true", help="do not print state changes")
    parser.add_argument(
        "--record",
        metavar="FILE",
        action="append",
        default=[],
        help="FILE.jsonl: every YieldDecision as one JSON line; FILE.mcap: every stream of the vehicle "
        "as it was on the wire (giveway record); repeatable",
    )
    add_params_arguments(parser, str(sim_params.DEFAULT_PARAMS))
    add_runtime_arguments(parser)


def run(args: argparse.Namespace) -> int:
    try:
        params = sim_params.load(args.params, args.overrides)
    except ParamsError as exc:
        print(f"giveway bridge: {exc}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="giveway-bridge-") as tmp:
        workdir = Path(args.workdir or tmp)
        try:
            sc = _scenario(args, workdir)
        except (KeyError, ValueError, FileNotFoundError, RuntimeError) as exc:
            print(f"giveway bridge: {exc}", file=sys.stderr)
            return 2
        outdir = Path(args.keep_sumo_output) if args.keep_sumo_output else workdir
        outdir.mkdir(parents=True, exist_ok=True)
        link = None
        emit = (lambda _m: None) if args.quiet else (lambda m: print(m, flush=True))
        episodes: list[Episode] = []
        stamp_base = 0.0  # a baseline policy drives ego without a pipeline: no time to follow
        files = contextlib.ExitStack()
        for path in mcap_paths(args.record):
            files.enter_context(recorded(path, runtime_from_args(args), lambda m: print(m, flush=True)))
        if args.policy == "giveway":
            hint = latency_hint(params, args.noise)
            if hint:
                print(hint, file=sys.stderr, flush=True)
            link, stamp_base = _pipeline_link(
                args, params, emit, lambda: episodes[0] if episodes else None, files=files
            )
        try:
            episodes.append(
                Episode(
                    sc,
                    args.policy,
                    params,
                    outdir,
                    link=link,
                    clock=args.clock,
                    noise=args.noise,
                    stamp_base=stamp_base,
                    on_event=emit,
                )
            )
            result = episodes[0].run()
        except ValueError as exc:
            print(f"giveway bridge: {exc}", file=sys.stderr)
            return 2
        except RuntimeError as exc:
            print(f"giveway bridge: {exc}", file=sys.stderr)
            return 1
        finally:
            if link is not None:
                link.close()
            files.close()
    print(verdict_line(result), flush=True)
    if args.json_out:
        Path(args.json_out).write_text(
            json.dumps({"success": result.success, "verdict": result.verdict()}, indent=2)
        )
    return 0


def latency_hint(params: sim_params.SimParams, noise: str) -> str | None:
    """What a decider the user runs must be told about ``noise``'s latency: ``giveway eval``
    and ``giveway demo`` tell the decider they start, the bridge starts none."""
    try:
        latency = params.noise_profile(noise).latency
    except ValueError:
        return None  # the episode refuses an unknown profile with its own message
    if latency <= 0.0:
        return None
    return (
        f"giveway bridge: noise profile {noise!r} delivers the objects {latency:g} s after they were"
        f" seen; start the decider with --set perception_latency={latency:g} (giveway eval and"
        " giveway demo do), or it judges a gap as if a yielding ego started that much sooner"
    )


def _scenario(args: argparse.Namespace, workdir: Path) -> scenarios.Scenario:
    """The episode's scenario: a suite one, or the network and routes given."""
    seed = args.seed * 1000 + args.episode
    if args.net:
        if not args.routes:
            raise ValueError("--net needs --routes")
        return scenarios.from_files(args.net, args.routes, args.ego, workdir, seed)
    return scenarios.build(args.scenario, workdir, seed)


def _pipeline_link(args: argparse.Namespace, params, emit, episode, *, files: contextlib.ExitStack):
    """(the link to the pipeline on the bus, where this run's pipeline time starts); it
    prints the decisions unless ``--quiet`` (``episode()``: the running Episode) and writes
    them to the ``--record`` .jsonl files (opened in ``files``)."""
    from giveway.sim.pipeline import PipelineLink

    outs = [files.enter_context(Path(p).open("w")) for p in jsonl_paths(args.record)]
    printer = None if args.quiet else decision_printer(emit, episode)

    def on_decision(msg) -> None:
        if printer is not None:
            printer(msg)
        for out in outs:
            out.write(json.dumps(decision_line(msg, episode())) + "\n")

    link = PipelineLink(runtime_from_args(args), on_decision=on_decision if printer or outs else None)
    return link, stamp_base_after(link.pipeline_time(PIPELINE_TIME_WAIT_S), params.bridge.stamp_gap)


def stamp_base_after(pipeline_time: float | None, gap: float) -> float:
    """Where this run's pipeline time starts: services that outlive a bridge run reject
    stamps not after the newest they saw (out of order) and would never answer a second run
    that started at 0 again. So a run against a pipeline that already has a time starts
    ``gap`` after it, rounded up to whole 100 s; with no FSM answering, at 0."""
    if pipeline_time is None:
        return 0.0
    return math.ceil((pipeline_time + gap) / 100.0) * 100.0


def verdict_line(r) -> str:
    return (
        f"VERDICT {'SUCCESS' if r.success else 'FAILURE'}: {r.scenario} episode {r.episode_seed}, policy {r.policy}"
        f" | collision={r.collision} conflicts={r.conflicts}"
        f" (min TTC {r.min_ttc}, max DRAC {r.max_drac},"
        f" min PET {r.min_pet}) disturbances={r.disturbances} deadlock={r.deadlock}"
        f" unnecessary_stops={r.unnecessary_stops} time_through={r.time_through_s} s"
        f" stale_steps={r.stale_steps}" + (f" ({r.note})" if r.note else "")
        + "".join(f"\n  disturbed {d}" for d in r.disturbed)
    )


def decision_printer(emit, episode=None):
    """Print a decision when its kind changes or a new vehicle is yielded to (not each repeat).

    ``episode()`` gives the running Episode: it names the SUMO vehicle behind a track, so a
    person can find it, and tells warm-up frames from the episode's own.
    """
    state: dict = {"kind": None, "seen": set()}

    def name(tid: int) -> str:
        ep = episode() if episode is not None else None
        vid = ep.vehicle_of(tid) if ep is not None else None
        return f"{tid} ({vid})" if vid else str(tid)

    def on_decision(msg) -> None:
        d = msg.decision
        ep = episode() if episode is not None else None
        # back to simulation time (the bridge's stamp offsets)
        t = msg.source_stamp - (ep.stamp_base if ep is not None else 0.0) - WARMUP_LEAD
        if ep is not None and (ep.live_from is None or msg.source_stamp < ep.live_from):
            return  # a warm-up frame
        if d.kind != state["kind"]:
            state["kind"], state["seen"] = d.kind, set()
        elif d.kind != "yield" or set(d.yield_to) <= state["seen"]:
            return
        if d.kind == "yield":
            new = [x for x in d.yield_to if x not in state["seen"]]
            state["seen"] |= set(d.yield_to)
            ttc = f"{d.min_ttc:.2f} s" if d.min_ttc is not None else "n/a"
            emit(
                f"t={t:6.1f} s  decision YIELD to {', '.join(name(x) for x in new)} "
                f"(min TTC {ttc}, "
                f"{d.distance_to_stop_line:.1f} m to {d.stop_line}): {d.reason}"
            )
        elif d.kind == "fail_safe":
            emit(f"t={t:6.1f} s  decision FAIL-SAFE: {d.reason}")
        elif d.kind in ("clear", "committed"):
            emit(
                f"t={t:6.1f} s  decision {d.kind} at {d.stop_line} "
                f"({d.distance_to_stop_line:.1f} m)"
            )
        else:
            emit(f"t={t:6.1f} s  decision {d.kind}")

    return on_decision
