"""``giveway replay``: drive recorded traffic on a Lanelet2 map through the real services.

    giveway replay --map MAP.osm --origin LAT,LON --tracks FILE.csv --ego auto \\
        --policy giveway,never-yield --json OUT [--ego-mode pipeline|log] [--tracks-out DIR]
        [--noise PROFILE --seed N] [--decisions FILE.jsonl] [--record FILE.mcap]
"""

import argparse
import contextlib
import json
from pathlib import Path

from giveway.replay import params as replay_params
from giveway.replay.case import EgoCase, ReplayError, crosses_a_line, prepare
from giveway.replay.decisions import ReplayDecisionLog
from giveway.replay.drive import Setting
from giveway.replay.drive import run as drive
from giveway.replay.longitudinal import Limits
from giveway.replay.perception import RecordedPerception, run_seed
from giveway.replay.referee import judge, priority_of
from giveway.replay.summary import agreement, summarize
from giveway.replay.tracks import Recording, TracksError, read_tracks, write_csv

POLICIES = ("giveway", "never-yield")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--map", required=True, type=Path, help="Lanelet2 map (.osm)")
    p.add_argument("--origin", required=True, metavar="LAT,LON", help="the map's projection origin [deg]")
    p.add_argument("--tracks", required=True, type=Path, help="the recording")
    p.add_argument("--layout", default="csv", help="the recording's layout (default: csv)")
    p.add_argument("--ego", default="auto", help="track id(s) to drive as ego, comma-separated, or auto")
    p.add_argument("--ego-mode", choices=("pipeline", "log"), default="pipeline")
    p.add_argument("--policy", default="giveway", help=f"comma-separated, of {', '.join(POLICIES)}")
    p.add_argument("--json", required=True, type=Path, help="the verdicts")
    p.add_argument("--tracks-out", type=Path, help="per policy and ego track, the recording with ego as driven")
    p.add_argument("--workdir", type=Path, default=Path("giveway-replay"), help="service logs")
    p.add_argument("--params", type=Path, help="a replay.yaml of yours, merged over the package's")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--record", type=Path, metavar="FILE.mcap",
                   help="every stream of the giveway policy's runs as on the wire (giveway record / play)")
    p.add_argument("--noise", default="none", metavar="PROFILE",
                   help="the others through a perception noise profile of the closed loop"
                   " (sim.yaml: none, mild, harsh, urban)")
    p.add_argument("--seed", type=int, default=1, help="the noise's seed (each run's: from it and the ego track)")
    p.add_argument("--report", type=Path, metavar="DIR",
                   help="the explaining figure of every giveway run: DIR/runs/track-<id>.png"
                   " (drawn from --record's file, else DIR/giveway.mcap)")
    p.add_argument("--decisions", type=Path, metavar="FILE.jsonl",
                   help="every YieldDecision of the giveway policy's runs as a JSON line, tagged with the run")


def run(args: argparse.Namespace) -> int:
    policies = [p.strip() for p in args.policy.split(",") if p.strip()]
    unknown = [p for p in policies if p not in POLICIES]
    if unknown:
        raise SystemExit(f"giveway replay: unknown policy {', '.join(unknown)} (known: {', '.join(POLICIES)})")
    if args.ego_mode == "log" and policies != ["giveway"]:
        raise SystemExit("giveway replay: --ego-mode log replays the human; only --policy giveway decides on it")
    if args.record is not None and args.record.suffix != ".mcap":
        raise SystemExit(f"giveway replay: --record {args.record}: give a .mcap file (every stream)")
    if args.report is not None and args.record is None:
        args.record = args.report / "giveway.mcap"
    params = replay_params.load(args.params, args.set)
    sim = _sim_params(args.noise)
    origin = _origin(args.origin)
    try:
        recording = read_tracks(args.tracks, args.layout)
    except TracksError as exc:
        raise SystemExit(f"giveway replay: {exc}") from None
    lanes, stops = _map(args.map, origin)
    cases = _cases(recording, lanes, stops, params, args.ego)
    out: dict = {"policies": {}}
    with _progress() as bar:
        for policy in policies:
            task = bar.add_task(f"{policy:12s}", total=len(cases))
            runs = _run_policy(policy, cases, recording, lanes, params=params, sim=sim, args=args, origin=origin,
                               done=lambda task=task: bar.advance(task))
            out["policies"][policy] = summarize(runs, mode=args.ego_mode)
            if policy == "giveway" and args.report is not None:
                _figures(args, cases, runs, recording)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=2) + "\n")
    for policy, block in out["policies"].items():
        print(
            f"{policy}: runs={block['runs']} success={block['success_ratio']:.3f} "
            f"at_fault={block['at_fault_collisions']} near_misses={block['near_misses']} "
            f"deadlocks={block['deadlocks']} progress={block['mean_progress_ratio']}"
        )
    return 0


def _sim_params(noise: str):
    """The closed loop's parameters (the lockstep's timeouts, the noise profiles), once;
    ``noise`` must name one of its profiles."""
    from giveway.sim.params import load as sim_load

    sim = sim_load()
    try:
        sim.noise_profile(noise)
    except ValueError as exc:
        raise SystemExit(f"giveway replay: --noise: {exc}") from None
    return sim


def _origin(text: str) -> tuple[float, float]:
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise SystemExit(f"giveway replay: --origin {text!r} must be LAT,LON in degrees") from None
    return lat, lon


def _map(path: Path, origin: tuple[float, float]):
    from giveway.services.map import MapLoadError, MapParams, load_map

    try:
        return load_map(path, MapParams(lanelet2_origin=origin)).to_messages()
    except MapLoadError as exc:
        raise SystemExit(f"giveway replay: {exc}") from None


NOT_EGO = ("pedestrian", "bicycle")  # --ego auto drives vehicles only


def _cases(recording: Recording, lanes, stops, params, ego: str) -> list[EgoCase]:
    if ego == "auto":
        cases = []
        for tid in sorted(recording.tracks):
            if recording.tracks[tid].object_class in NOT_EGO:
                continue
            try:
                case = prepare(recording, tid, lanes, stops, params)
            except ReplayError:
                continue
            if crosses_a_line(case):
                cases.append(case)
        if not cases:
            raise SystemExit("giveway replay: no track crosses a yield, stop or all-way-stop line of the map")
        return cases
    try:
        ids = [int(v) for v in ego.split(",")]
    except ValueError:
        raise SystemExit(f"giveway replay: --ego {ego!r} must be track ids or auto") from None
    try:
        return [prepare(recording, tid, lanes, stops, params) for tid in ids]
    except ReplayError as exc:
        raise SystemExit(f"giveway replay: {exc}") from None


def _progress():
    """A progress bar of runs per policy, on stderr."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                    console=Console(stderr=True))


def _run_policy(policy, cases, recording, lanes, *, params, sim, args, origin, done=lambda: None) -> list[dict]:
    from giveway.sim import closed_loop

    loop = closed_loop.load()
    vehicle = {**_vehicle_defaults(), **loop.vehicle}
    setting = Setting(
        policy=policy,
        mode=args.ego_mode,
        limits=Limits(max_accel=float(vehicle["max_accel"]), max_decel=float(vehicle["emergency_decel"])),
        max_speed=float(vehicle["max_speed"]),
        bridge=sim.bridge,
        dt=params.step_length,
        until=recording.end,
        noise=None if args.noise == "none" else sim.noise[args.noise],
    )
    runs = []
    if policy == "never-yield":
        for case in cases:
            runs.append(_one(case, recording, lanes, setting, params, args, link=None, stamp=0.0, health=None))
            done()
        return runs
    from giveway.runtime import RuntimeConfig
    from giveway.sim.pipeline import PipelineLink
    from giveway.sim.stack import Stack

    latency = sim.noise[args.noise].latency
    with (
        Stack(args.workdir / "logs", settings=loop.flags(perception_latency=latency)) as stack,
        contextlib.ExitStack() as recording_to,
    ):
        stack.start(None)
        if args.record is not None:
            from giveway.sim.record import recorded

            recording_to.enter_context(recorded(str(args.record), RuntimeConfig(connect=[stack.endpoint]), print))
        stack.serve_map(args.map, "--origin", f"{origin[0]},{origin[1]}")
        log = None if args.decisions is None else ReplayDecisionLog(args.decisions)
        link = PipelineLink(RuntimeConfig(connect=[stack.endpoint]), on_decision=log)
        try:
            for case, stamp in zip(cases, stamp_bases(recording, len(cases)), strict=True):
                if log is not None:
                    log.started(case.track.track_id, stamp)
                runs.append(_one(case, recording, lanes, setting, params, args, link=link, stamp=stamp,
                                 health=stack.dead))
                done()
        finally:
            link.close()
            if log is not None:
                log.close()
    return runs


def stamp_bases(recording: Recording, n: int) -> list[float]:
    """[s] the pipeline time each of ``n`` runs starts from: 300 s apart beyond the recording's
    length, so that each run is an episode of its own to the services and the report."""
    return [k * (recording.end - recording.start + 300.0) for k in range(n)]


def _figures(args, cases: list[EgoCase], runs: list[dict], recording: Recording) -> None:
    """The explaining figure of every giveway run, from the runs' recording."""
    from giveway.record.report import episode_figures
    from giveway.sim.warmup import WARMUP_LEAD

    titles = [f"{recording.source} track {r['track']}: {'success' if r['success'] else 'FAILED'}" for r in runs]
    outs = [args.report / "runs" / f"track-{c.track.track_id}.png" for c in cases]
    t0s = [b + WARMUP_LEAD for b in stamp_bases(recording, len(cases))]
    drawn = episode_figures(args.record, outs, titles=titles, t0s=t0s)
    print(f"explaining figures of {len(drawn)} runs in {args.report / 'runs'}")


def _perception(args, setting: Setting, track_id: int) -> RecordedPerception | None:
    """The others through ``--noise`` (None for ``none``: as recorded, every one of them)."""
    if setting.noise is None:
        return None
    return RecordedPerception(
        setting.noise, fov=setting.bridge.fov_range, seed=run_seed(args.seed, track_id), step=setting.dt
    )


def _one(case, recording, lanes, setting, params, args, *, link, stamp, health) -> dict:
    done = drive(case, recording, lanes, setting, link=link, stamp_base=stamp, health=health,
                 perception=_perception(args, setting, case.track.track_id))
    ego = done.track(case) if setting.mode == "pipeline" else case.track
    priority = priority_of(case, ego, recording, lanes, params)
    verdict = judge(case, ego, recording, priority, params)
    verdict["stale_steps"] = done.stale
    verdict["steps"] = len(done.t)
    verdict["_agreement"] = agreement(case, done, recording, priority)
    if args.tracks_out is not None:
        args.tracks_out.mkdir(parents=True, exist_ok=True)
        tracks = {**recording.tracks, case.track.track_id: ego}
        write_csv(Recording(recording.source, tracks), args.tracks_out / f"{setting.policy}_{case.track.track_id}.csv")
    print(
        f"{setting.policy} track {case.track.track_id}: {'ok' if verdict['success'] else 'FAIL'} "
        f"at_fault={verdict['at_fault_collisions']} near_misses={verdict['near_misses']} "
        f"progress={verdict['progress_ratio']}"
    )
    return verdict


def _vehicle_defaults() -> dict:
    from giveway.runtime.vehicle import VehicleParams

    return VehicleParams.defaults()
