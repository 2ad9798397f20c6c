"""`giveway replay` through the real services on the Lanelet2 example map, with a hand-built
recording (giveway.replay.synth): the pipeline yields where a driver that does not collides,
the verdicts come back from the written tracks, the open loop reports its agreement."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from giveway.replay import params as replay_params
from giveway.replay.case import prepare
from giveway.replay.referee import judge, priority_tracks
from giveway.replay.synth import yield_cross
from giveway.replay.tracks import read_tracks, write_csv
from giveway.services.map import MapParams, load_map

EXAMPLE = Path(__file__).resolve().parents[2].parent / "shared" / "maps" / "lanelet2_mapping_example.osm"
ORIGIN = "49.0,8.4"
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not EXAMPLE.is_file(), reason=f"the Lanelet2 example map belongs at {EXAMPLE}"),
]


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    folder = tmp_path_factory.mktemp("replay")
    lanes, stops = load_map(EXAMPLE, MapParams(lanelet2_origin=(49.0, 8.4))).to_messages()
    write_csv(yield_cross(lanes), folder / "yield_cross.csv")
    return folder, lanes, stops


def replay(folder: Path, *args: str) -> subprocess.CompletedProcess:
    argv = ["replay", "--map", str(EXAMPLE), "--origin", ORIGIN, "--tracks", str(folder / "yield_cross.csv"), *args]
    return subprocess.run(
        [sys.executable, "-m", "giveway.cli", *argv], capture_output=True, text=True, timeout=300, cwd=folder
    )


def test_giveway_yields_never_yield_collides_and_the_written_tracks_give_the_same_verdicts(scene):
    folder, lanes, stops = scene
    out, tracks = folder / "closed.json", folder / "tracks"
    done = replay(
        folder, "--ego", "auto", "--policy", "giveway,never-yield", "--json", str(out),
        "--tracks-out", str(tracks), "--workdir", str(folder / "w1"),
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    policies = json.loads(out.read_text())["policies"]
    ours, naive = policies["giveway"], policies["never-yield"]
    assert ours["runs"] == naive["runs"] == 1  # --ego auto: the one track that crosses a yield line
    assert ours["at_fault_collisions"] == 0 and ours["near_misses"] == 0 and ours["deadlocks"] == 0
    assert ours["success_ratio"] == 1.0 and ours["mean_progress_ratio"] >= 0.8
    assert ours["per_run"][0]["stale_steps"] == 0
    assert naive["at_fault_collisions"] + naive["near_misses"] >= 1  # the referee has teeth
    # re-judged from the written tracks alone: the same verdicts
    recording = read_tracks(folder / "yield_cross.csv")
    params = replay_params.load()
    case = prepare(recording, 1, lanes, stops, params)
    priority = priority_tracks(recording, case, lanes, params)
    assert priority == {2, 3, 4}
    for policy, block in policies.items():
        driven = read_tracks(tracks / f"{policy}_1.csv").tracks[1]
        again = judge(case, driven, recording, priority, params)
        (run,) = block["per_run"]
        assert {k: run[k] for k in again} == again, policy


def test_the_open_loop_decides_on_the_human_and_the_same_run_gives_the_same_json(scene):
    folder, _, _ = scene
    outs = []
    for k in range(2):
        out = folder / f"open{k}.json"
        done = replay(folder, "--ego", "1", "--ego-mode", "log", "--json", str(out), "--workdir", str(folder / f"o{k}"))
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
        outs.append(json.loads(out.read_text()))
    assert outs[0] == outs[1]
    block = outs[0]["policies"]["giveway"]
    assert block["per_run"][0]["progress_ratio"] == pytest.approx(1.0, abs=0.02)  # the human's own drive
    assert block["agreement"]["go"] is not None and block["agreement"]["wait"] is not None


def test_a_bad_recording_is_named_by_row_and_column(scene, tmp_path):
    folder, _, _ = scene
    bad = tmp_path / "bad.csv"
    lines = (folder / "yield_cross.csv").read_text().splitlines()
    lines[5] = lines[5].replace(",car,", ",car,oops,", 1).rsplit(",", 1)[0]
    bad.write_text("\n".join(lines) + "\n")
    done = subprocess.run(
        [sys.executable, "-m", "giveway.cli", "replay", "--map", str(EXAMPLE), "--origin", ORIGIN, "--tracks",
         str(bad), "--json", str(tmp_path / "x.json")],
        capture_output=True, text=True, timeout=120,
    )
    assert done.returncode != 0
    assert f"{bad}, row 6, column x: 'oops' is not a number" in done.stderr
