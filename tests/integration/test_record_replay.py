"""`giveway replay --record FILE.mcap`: the replay's streams in a recording that reads back,
every ObjectList answered by a decision in it."""

import subprocess
import sys
from pathlib import Path

import pytest

from giveway.record.reader import read
from giveway.replay.synth import yield_cross
from giveway.replay.tracks import write_csv
from giveway.services.map import MapParams, load_map

EXAMPLE = Path(__file__).resolve().parents[2].parent / "shared" / "maps" / "lanelet2_mapping_example.osm"
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not EXAMPLE.is_file(), reason=f"the Lanelet2 example map belongs at {EXAMPLE}"),
]


def test_replay_records_every_stream_of_its_run(tmp_path: Path):
    lanes, _ = load_map(EXAMPLE, MapParams(lanelet2_origin=(49.0, 8.4))).to_messages()
    write_csv(yield_cross(lanes), tmp_path / "yield_cross.csv")
    argv = ["replay", "--map", str(EXAMPLE), "--origin", "49.0,8.4", "--tracks", str(tmp_path / "yield_cross.csv"),
            "--ego", "auto", "--policy", "giveway", "--json", "out.json", "--record", "replay.mcap"]
    done = subprocess.run([sys.executable, "-m", "giveway.cli", *argv], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "(dropped 0, rejected 0)" in done.stdout
    recorded = read(tmp_path / "replay.mcap")
    paths = {r.stream.path for r in recorded}
    assert {"map/lanes", "map/stop_lines", "ego/state", "ego/route", "perception/objects", "prediction/objects",
            "decision/yield", "behavior/state"} <= paths
    objects = [r.envelope.stamp for r in recorded if r.stream.path == "perception/objects"]
    decided = {round(r.envelope.message.source_stamp, 6) for r in recorded if r.stream.path == "decision/yield"}
    lockstep = objects[-100:]  # the run's last steps, after its warm-up
    assert lockstep and {round(s, 6) for s in lockstep} <= decided


def test_replay_refuses_a_record_file_it_cannot_write(tmp_path: Path):
    argv = ["replay", "--map", str(EXAMPLE), "--origin", "49.0,8.4", "--tracks", "none.csv", "--json", "o.json",
            "--record", "decisions.jsonl"]
    done = subprocess.run([sys.executable, "-m", "giveway.cli", *argv], capture_output=True, text=True, timeout=120,
                          cwd=tmp_path)
    assert done.returncode != 0 and "give a .mcap file" in done.stderr
