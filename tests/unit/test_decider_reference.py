"""The pure-Python reference and the vectorised core decide identically; the parameters'
validation names the field (that the YAML, the model and the README table agree:
tests/unit/test_params_docs.py)."""

import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from giveway.runtime.params import ParamsError, load_params
from giveway.services.yield_decider import core, reference
from giveway.services.yield_decider.inputs import DeciderState
from giveway.services.yield_decider.params import DEFAULT_PARAMS, DeciderParams
from giveway.testing import decider_scenes as scenes

# these tests read every agent's filter from the decision
P = load_params(DeciderParams, DEFAULT_PARAMS, ["list_filtered_agents=true"])

SCENES = {
    "figure4": scenes.figure4,
    "roundabout": scenes.roundabout,
    "roundabout_standing": lambda: scenes.roundabout(math.radians(-110.0), 0.0),
    "t_junction": scenes.t_junction,
    "left_turn": scenes.left_turn,
    "highway_merge": scenes.highway_merge,
    "overtaking": scenes.overtaking,
    **{
        f"crowded_{n}_{seed}": (lambda n=n, seed=seed: scenes.crowded(n, seed))
        for n, seed in ((10, 1), (40, 2), (80, 3))
    },
}


def assert_same(a, b):
    da, db = a.decision, b.decision
    assert da.kind == db.kind
    assert getattr(da, "yield_to", None) == getattr(db, "yield_to", None)
    assert a.leader == b.leader
    assert len(da.agents) == len(db.agents)
    for x, y in zip(da.agents, db.agents, strict=True):
        assert (x.track_id, x.verdict, x.mode_index, x.mode_kind) == (
            y.track_id,
            y.verdict,
            y.mode_index,
            y.mode_kind,
        )
        for name in (
            "ttc",
            "lateral_gap",
            "longitudinal_gap",
            "conflict_arc_length",
            "lateral_offset",
            "heading_difference",
        ):
            u, v = getattr(x, name), getattr(y, name)
            assert (u is None) == (v is None), (x.track_id, name)
            if u is not None:
                assert u == pytest.approx(v, abs=1e-6), (x.track_id, name)


@pytest.mark.parametrize("name", sorted(SCENES))
def test_reference_and_core_decide_identically(name: str):
    inputs = SCENES[name]().inputs()
    c, cs = core.decide(inputs, DeciderState(), P, scenes.STAMP)
    r, rs = reference.decide(inputs, DeciderState(), P, scenes.STAMP)
    assert_same(c, r)
    assert cs == rs


def test_crowded_scenes_exercise_every_verdict():
    seen = set()
    for n, seed in ((10, 1), (40, 2), (80, 3)):
        d, _ = core.decide(scenes.crowded(n, seed).inputs(), DeciderState(), P, scenes.STAMP)
        seen |= {a.verdict for a in d.decision.agents}
    seen |= {
        a.verdict
        for a in core.decide(scenes.figure4().inputs(), DeciderState(), P, scenes.STAMP)[
            0
        ].decision.agents
    }
    assert {"route_follower", "collision", "no_intersection", "enters_before_stop_line"} <= seen


@pytest.mark.parametrize(
    "override, problem",
    [
        ("time_threshold=-1", "time_threshold"),
        ("yield_kinds=[traffic_light]", "traffic_light"),
        ("emergency_ttc=5", "emergency_ttc"),
        ("no_such_param=1", "no_such_param"),
        ("max_yaw_deviation=120", "max_yaw_deviation"),
    ],
)
def test_bad_parameters_are_rejected_with_the_field_named(override: str, problem: str):
    with pytest.raises(ParamsError, match=problem):
        load_params(DeciderParams, DEFAULT_PARAMS, [override])


def test_cli_rejects_bad_params_and_prints_good_ones():
    bad = subprocess.run(
        [sys.executable, "-m", "giveway.cli", "decider", "params", "--set", "lateral_safety=-2"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "lateral_safety" in bad.stderr
    good = subprocess.run(
        [sys.executable, "-m", "giveway.cli", "decider", "params", "--set", "time_threshold=4.5"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert good.returncode == 0 and yaml.safe_load(good.stdout)["time_threshold"] == 4.5


def test_bench_reports_both_implementations(tmp_path: Path):
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "giveway.cli",
            "bench",
            "decider",
            "--agents",
            "5,20",
            "--repeat",
            "3",
            "--reference-repeat",
            "1",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    import json

    data = json.loads(out.read_text())["agents"]
    assert set(data) == {"5", "20"}
    for row in data.values():
        assert row["identical"] is True
        assert (
            row["core_ms"]["p50"] > 0 and row["reference_ms"]["p99"] >= row["reference_ms"]["p50"]
        )
        assert row["ratio"] == pytest.approx(row["reference_ms"]["p50"] / row["core_ms"]["p50"])
