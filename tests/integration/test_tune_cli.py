"""`giveway tune` end to end on one training scenario: SUMO's driver as the time baseline, the
defaults as the first trial, the chosen parameters written where eval and the services read them."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import REPO

from giveway.sim import tune

pytestmark = pytest.mark.slow


def test_two_trials_on_a_training_scenario_write_loadable_parameters(tmp_path: Path):
    out = tmp_path / "tuned"
    done = subprocess.run(
        [sys.executable, "-m", "giveway.cli", "tune", "--suite", "u_turn:1", "--episodes", "1",
         "--trials", "2", "--out", str(out)],
        capture_output=True, text=True, cwd=REPO, timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    trials = json.loads((out / "trials.json").read_text())
    assert [t["state"] for t in trials] == ["COMPLETE", "COMPLETE"]
    defaults = {f"{r.service}.{r.name}": tune._default(r) for r in tune.load_space(tune.SPACE)}
    assert trials[0]["params"] == pytest.approx(defaults)
    assert all(0.0 <= t["success_ratio"] <= 1.0 for t in trials)
    chosen = yaml.safe_load((out / "tuned.yaml").read_text())
    assert set(chosen) == {"decider", "fsm"}
    assert yaml.safe_load((out / "decider.yaml").read_text()) == chosen["decider"]
    refused = subprocess.run(
        [sys.executable, "-m", "giveway.cli", "tune", "--suite", "generated-test", "--out", str(tmp_path / "x")],
        capture_output=True, text=True, cwd=REPO, timeout=60,
    )
    assert refused.returncode == 2 and "tune on generated-train" in refused.stderr
