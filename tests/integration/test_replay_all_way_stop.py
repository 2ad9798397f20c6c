"""`giveway replay` on a hand-made Lanelet2 4-way stop (giveway.replay.four_way_stop) through
the real services: ego stops at its line and goes in the order of arrival, a driver that
does not stop is caught by the referee, the written tracks give the same verdicts, and the
open loop waits where the human waited."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from giveway.replay import four_way_stop
from giveway.replay import params as replay_params
from giveway.replay.case import prepare
from giveway.replay.referee import judge, priority_of
from giveway.replay.tracks import read_tracks, write_csv
from giveway.schemas import decode_envelope
from giveway.schemas.v1 import YieldDecision
from giveway.services.map import MapParams, load_map

pytestmark = pytest.mark.slow
ORIGIN = "49.0,8.4"


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    folder = tmp_path_factory.mktemp("four_way_stop")
    four_way_stop.build_map(folder / "map.osm")
    write_csv(four_way_stop.recording(), folder / "tracks.csv")
    lanes, stops = load_map(folder / "map.osm", MapParams(lanelet2_origin=four_way_stop.ORIGIN)).to_messages()
    return folder, lanes, stops


def replay(folder: Path, *args: str) -> subprocess.CompletedProcess:
    argv = [
        "replay", "--map", str(folder / "map.osm"), "--origin", ORIGIN, "--tracks", str(folder / "tracks.csv"), *args
    ]
    return subprocess.run(
        [sys.executable, "-m", "giveway.cli", *argv], capture_output=True, text=True, timeout=600, cwd=folder
    )


def reasons(path: Path) -> list[str]:
    out = []
    with path.open("rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            if channel.topic.endswith("/decision/yield/@v1"):
                d = decode_envelope(message.data, YieldDecision).message.decision
                if d.kind == "yield":
                    out.append(d.reason)
    return out


def test_every_driver_as_ego_stops_and_waits_its_turn_never_yield_is_caught(scene):
    folder, lanes, stops = scene
    out, tracks, record = folder / "closed.json", folder / "tracks", folder / "run.mcap"
    done = replay(
        folder, "--ego", "auto", "--policy", "giveway,never-yield", "--json", str(out),
        "--tracks-out", str(tracks), "--workdir", str(folder / "w1"), "--record", str(record),
        "--report", str(folder / "report"),
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    policies = json.loads(out.read_text())["policies"]
    ours, naive = policies["giveway"], policies["never-yield"]
    assert ours["runs"] == naive["runs"] == 4  # --ego auto: every track crosses an all-way-stop line
    assert ours["at_fault_collisions"] == 0 and ours["near_misses"] == 0 and ours["deadlocks"] == 0
    assert ours["stop_violations"] == 0 and ours["success_ratio"] == 1.0
    assert ours["mean_progress_ratio"] >= 0.8
    assert naive["stop_violations"] == 4 and naive["at_fault_collisions"] + naive["near_misses"] >= 1
    figures = sorted((folder / "report" / "runs").glob("track-*.png"))
    assert [f.name for f in figures] == [f"track-{k}.png" for k in (1, 2, 3, 4)]
    assert all(f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for f in figures)
    # the human's run (track 1): it waited for track 3, which stopped before it, and said so
    said = reasons(record)
    assert any("all-way stop: 3 stopped" in r and "before ego" in r for r in said), said[-5:]
    # re-judged from the written tracks alone: the same verdicts
    recording = read_tracks(folder / "tracks.csv")
    params = replay_params.load()
    for run in ours["per_run"]:
        tid = run["track"]
        case = prepare(recording, tid, lanes, stops, params)
        driven = read_tracks(tracks / f"giveway_{tid}.csv").tracks[tid]
        again = judge(case, driven, recording, priority_of(case, driven, recording, lanes, params), params)
        assert {k: run[k] for k in again} == again, tid


def test_the_open_loop_waits_where_the_human_waited_its_turn(scene):
    folder, _, _ = scene
    out = folder / "open.json"
    done = replay(folder, "--ego", "1", "--ego-mode", "log", "--json", str(out), "--workdir", str(folder / "o"))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    agreement = json.loads(out.read_text())["policies"]["giveway"]["agreement"]
    assert agreement["wait"] is not None and agreement["wait"] >= 0.9, agreement
    assert agreement["go"] >= 0.9, agreement


def test_through_a_noise_profile_the_same_seed_gives_the_same_json_and_every_decision_is_logged(scene):
    folder, _, _ = scene
    outs = []
    for k in range(2):
        out, log = folder / f"noisy{k}.json", folder / f"noisy{k}.jsonl"
        done = replay(folder, "--ego", "1", "--noise", "urban", "--seed", "3", "--json", str(out),
                      "--decisions", str(log), "--workdir", str(folder / f"n{k}"))
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
        outs.append(out.read_text())
        rows = [json.loads(r) for r in log.read_text().splitlines()]
        run = [r for r in rows if r["track"] == 1]
        assert run and {r["message"]["decision"]["kind"] for r in run} >= {"yield"}
        assert max(r["t"] for r in run) > four_way_stop.recording().tracks[1].t[0] + 10.0
    assert outs[0] == outs[1]
    verdict = json.loads(outs[0])["policies"]["giveway"]
    assert verdict["at_fault_collisions"] == 0, verdict
