"""The machine-pause probe `giveway bench prediction` prints beside its figures."""

import math

import pytest

from giveway.bench.stalls import PAUSE_S, Stalls, measure_stalls


def test_a_gap_in_the_clock_longer_than_the_pause_threshold_is_counted():
    # a clock read every 0.1 ms, except once 5 ms and once just under the threshold
    steps = [1e-4] * 10 + [5e-3] + [1e-4] * 10 + [PAUSE_S * 0.9] + [1e-4] * 10
    readings = iter([sum(steps[:i]) for i in range(len(steps) + 1)])
    stalls = measure_stalls(sum(steps) - 1e-9, clock=lambda: next(readings))
    assert stalls.gaps_ms == [pytest.approx(5.0)]
    assert stalls.lost_share == pytest.approx(5e-3 / stalls.seconds)


def test_hit_share_is_the_chance_of_at_least_one_pause_within_a_cycle():
    stalls = Stalls(seconds=10.0, gaps_ms=[2.0] * 50)  # 5 pauses a second
    assert stalls.per_second == 5.0
    assert stalls.hit_share(2.0) == pytest.approx(1.0 - math.exp(-5.0 * 0.002))
    assert stalls.hit_share(0.0) == 0.0
    summary = stalls.summary()
    assert summary["pause_p50_ms"] == 2.0 and summary["pause_max_ms"] == 2.0
    assert "5.0 pauses/s" in stalls.line()


def test_a_quiet_probe_reports_no_pause():
    stalls = Stalls(seconds=1.0, gaps_ms=[])
    assert stalls.per_second == 0.0 and stalls.summary()["pause_max_ms"] == 0.0


@pytest.mark.parametrize("seconds", ["0", "-1", "nan"])
def test_the_prediction_bench_refuses_a_busy_loop_of_no_time(seconds, capsys):
    import argparse

    from giveway.bench import prediction

    parser = argparse.ArgumentParser()
    prediction.add_arguments(parser)
    with pytest.raises(SystemExit):
        parser.parse_args(["--stall-seconds", seconds])
    assert "more than 0 s" in capsys.readouterr().err
