"""`giveway eval --jobs N`, its pure part: workers, key spaces, the serial order, pipeline times."""

import json
import random

import pytest

from giveway.schemas.keys import KeySpace
from giveway.sim import params as sim_params
from giveway.sim.jobs import in_serial_order, merge_decision_lines, vehicle_name, worker_count
from giveway.sim.runner import stamp_bases


def test_never_more_workers_than_episodes_and_at_least_one():
    assert worker_count(1, 10) == 1
    assert worker_count(4, 10) == 4
    assert worker_count(8, 3) == 3
    with pytest.raises(ValueError, match="at least 1"):
        worker_count(0, 3)


def test_every_worker_has_a_key_space_of_its_own_apart_from_the_serial_runs():
    names = [vehicle_name(k) for k in range(64)]
    assert len(set(names)) == 64 and "ego" not in names
    keys = {KeySpace(n).stream("perception/objects") for n in names}
    assert len(keys) == 64
    assert KeySpace("ego").stream("perception/objects") not in keys
    assert vehicle_name(3) == "ego-job3"
    with pytest.raises(ValueError):
        vehicle_name(-1)
    with pytest.raises(ValueError, match="vehicle id"):
        vehicle_name(1, base="a/b")


def test_results_come_back_in_the_serial_order_whatever_order_they_finished_in():
    order = list(range(9))
    random.Random(4).shuffle(order)
    finished = {}
    for i in order:  # as workers would hand them in
        finished[i] = f"episode {i}"
    assert in_serial_order(finished, 9) == [f"episode {i}" for i in range(9)]
    with pytest.raises(ValueError, match=r"missing \[2\]"):
        in_serial_order({0: "a", 1: "b"}, 3)
    with pytest.raises(ValueError, match=r"unknown \[5\]"):
        in_serial_order({0: "a", 5: "b"}, 1)


def test_each_episode_gets_the_serial_runs_pipeline_time_and_time_only_moves_on():
    bridge = sim_params.load(None, ["bridge.max_episode_s=180.05"]).bridge
    bases = stamp_bases(5, bridge, 0.0)
    stamp, serial = 0.0, []
    for _ in range(5):  # what the serial run always summed
        serial.append(stamp)
        stamp += bridge.max_episode_s + 300.0 + bridge.stamp_gap
    assert bases == serial
    assert all(b > a for a, b in zip(bases, bases[1:], strict=False))
    # a worker's episode k alone gets the same float as the k-th of the serial run
    assert stamp_bases(1, bridge, bases[3]) == [bases[3]]


def _line(scenario, episode, n):
    return json.dumps({"scenario": scenario, "episode": episode, "t": n, "vehicles": {}, "message": {}})


def test_decisions_of_all_workers_are_one_file_in_the_serial_order():
    order = [("a", 1000), ("a", 1001), ("b", 1000)]
    job0 = [_line(None, None, 0), _line("a", 1000, 1), _line("a", 1000, 2), _line("b", 1000, 3)]
    job1 = [_line(None, None, 4), _line("a", 1001, 5)]
    merged = [json.loads(line)["t"] for line in merge_decision_lines([job0, job1], order)]
    assert merged == [0, 4, 1, 2, 5, 3]
    with pytest.raises(ValueError, match="not in the run"):
        merge_decision_lines([[_line("c", 7, 0)]], order)
