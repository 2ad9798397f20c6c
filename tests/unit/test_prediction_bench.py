"""`giveway bench prediction` writes the documented JSON."""

import argparse
import json

from giveway.bench import prediction as bench


def test_bench_json_has_core_reference_and_ratio(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    out = tmp_path / "bench.json"
    args = parser.parse_args(["--agents", "3,6", "--cycles", "3", "--warmup", "1", "--grid", "3",
                              "--particles", "10", "--json", str(out)])
    assert bench.run(args) == 0
    data = json.loads(out.read_text())
    assert set(data["agents"]) == {"3", "6"}
    for row in data["agents"].values():
        for key in ("core_ms", "reference_ms"):
            assert 0.0 < row[key]["p50"] <= row[key]["p99"]
        assert row["ratio"] == row["reference_ms"]["p50"] / row["core_ms"]["p50"]
    assert "ratio" in capsys.readouterr().out
