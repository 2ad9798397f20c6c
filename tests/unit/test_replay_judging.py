"""The replay referee's stop-compliance and progress rules on plain arrays."""

import numpy as np
import pytest

from giveway.replay.judging import progress, stop_checks


def _drive(speeds, dt=0.1):
    v = np.array(speeds, dtype=float)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    return np.arange(len(v)) * dt, s, v


def test_a_full_stop_in_the_window_is_obeyed_a_rolling_one_is_not():
    # 8 m/s, brakes to 0 over 2 s (8 m), stands 1 s, goes again
    t, s, v = _drive([8.0] * 20 + list(np.linspace(8.0, 0.0, 21)) + [0.0] * 10 + list(np.linspace(0.0, 8.0, 30)))
    stand = float(s[45])
    (ok,) = stop_checks(s, v, {"stop:a": stand + 1.0})
    assert ok.crossed and ok.stopped and ok.min_speed == 0.0
    # the same drive against a line 10 m earlier: crossed at speed
    (rolled,) = stop_checks(s, v, {"stop:b": stand - 10.0})
    assert rolled.crossed and not rolled.stopped and rolled.min_speed > 0.5
    # a line ego never reaches is not a violation
    (far,) = stop_checks(s, v, {"stop:c": 1e4})
    assert not far.crossed and far.stopped and far.min_speed is None


def test_progress_against_the_human_and_deadlocks():
    t, s, v = _drive([10.0] * 101)  # 100 m in 10 s
    p = progress(t, s, end=50.0, human_time=4.0, recording_end=30.0)
    assert p.through and p.ego_time == pytest.approx(5.0) and p.ratio == pytest.approx(0.8) and not p.deadlock
    stuck = progress(t, np.minimum(s, 20.0), end=50.0, human_time=4.0, recording_end=30.0)
    assert not stuck.through and stuck.deadlock and stuck.ratio is None
    late = progress(t, s, end=50.0, human_time=4.0, recording_end=4.5)  # the recording ends first
    assert late.deadlock
