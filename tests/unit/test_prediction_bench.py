"""`giveway bench prediction` writes the documented JSON."""

import argparse
import json

from giveway.bench import prediction as bench
from giveway.schemas.v1 import ObjectList


def test_bench_json_has_core_reference_and_ratio(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    out = tmp_path / "bench.json"
    args = parser.parse_args(
        ["--agents", "3,6", "--cycles", "3", "--warmup", "1", "--grid", "3", "--particles", "10", "--json", str(out)]
    )
    assert bench.run(args) == 0
    data = json.loads(out.read_text())
    assert set(data["agents"]) == {"3", "6"}
    for row in data["agents"].values():
        for key in ("core_ms", "reference_ms"):
            assert 0.0 < row[key]["p50"] <= row[key]["p99"]
        assert row["ratio"] == row["reference_ms"]["p50"] / row["core_ms"]["p50"]
    assert "ratio" in capsys.readouterr().out


class _Recorder:
    """Stands in for a predictor: logs which cycle stamps it steps through, and when."""

    def __init__(self, name: str, log: list) -> None:
        self.name, self.log = name, log

    def step(self, objects, now):
        self.log.append((self.name, now))

    def __deepcopy__(self, memo):
        return _Recorder(self.name + "'", self.log)  # the copy logs to the same list


def test_bench_times_core_and_reference_on_the_same_cycles_in_turns():
    lists = [ObjectList(stamp=float(k), objects=[]) for k in range(7)]
    log: list = []
    core, ref = _Recorder("core", log), _Recorder("ref", log)
    (core_ms, core_cpu), (ref_ms, ref_cpu) = bench._time((core, ref), lists, warmup=2, block=3)
    untimed, timed = log[:14], log[14:]
    # Each drives the whole run once untimed first.
    assert untimed == [("core", float(k)) for k in range(7)] + [("ref", float(k)) for k in range(7)]
    # Then the same cycles 1000 s later, in turns of 3 cycles, the one starting a turn alternating.
    turns = [
        ("core", [0, 1, 2]),
        ("ref", [0, 1, 2]),
        ("ref", [3, 4, 5]),
        ("core", [3, 4, 5]),
        ("core", [6]),
        ("ref", [6]),
    ]
    assert timed == [(name, 1000.0 + k) for name, ks in turns for k in ks]
    # Every cycle but the warm-up ones is timed, for both.
    for times in (core_ms, core_cpu, ref_ms, ref_cpu):
        assert times.shape == (1, 5) and (times >= 0.0).all()


def test_bench_repeats_time_the_same_cycles_again_on_copies_of_the_warmed_predictors():
    lists = [ObjectList(stamp=float(k), objects=[]) for k in range(4)]
    log: list = []
    core, ref = _Recorder("core", log), _Recorder("ref", log)
    (core_ms, _), (ref_ms, _) = bench._time((core, ref), lists, warmup=1, block=2, repeats=3)
    untimed, timed = log[:8], log[8:]
    assert untimed == [("core", float(k)) for k in range(4)] + [("ref", float(k)) for k in range(4)]
    one_run = [("core", [0, 1]), ("ref", [0, 1]), ("ref", [2, 3]), ("core", [2, 3])]
    # The first repeat runs on the warmed predictors, the others each on a copy of the copy
    # kept from before the first timed cycle (a copy's name gets a ' per copying).
    expected = [
        (name + suffix, 1000.0 + k) for suffix in ("", "''", "''") for name, ks in one_run for k in ks
    ]
    assert timed == expected
    assert core_ms.shape == ref_ms.shape == (3, 3)
