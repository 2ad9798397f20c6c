"""The perception noise model on fake ground truth, seeded: what `--noise urban` does to a frame."""

import math
import random
import statistics

import pytest

from giveway.sim import params as sim_params
from giveway.sim.noise import Delay, Ghosts, Truth, perceive

PARAMS = sim_params.load()
URBAN = PARAMS.noise["urban"]
STEP = PARAMS.bridge.step_length


def car(vid: str, x: float, y: float = 0.0, v: float = 10.0) -> Truth:
    return Truth(vid, x, y, 0.0, v, 4.5, 1.8, 1.5, "car", "left")


class Ids:
    def __init__(self) -> None:
        self.ids: dict[str, int] = {}

    def __call__(self, vid: str) -> int:
        return self.ids.setdefault(vid, len(self.ids) + 1)


def frames(noise, truth, n: int, seed: int = 1) -> list[list]:
    rng, ids, ghosts = random.Random(seed), Ids(), Ghosts(noise, STEP)
    fov = noise.range or PARAMS.bridge.fov_range
    return [
        perceive(truth, (0.0, 0.0), noise, fov, rng, ids) + ghosts.frame((0.0, 0.0), fov, rng, ids)
        for _ in range(n)
    ]


def test_urban_is_the_profile_the_issue_asks_for():
    assert (URBAN.position_sigma, URBAN.miss_probability, URBAN.range, URBAN.latency) == (0.5, 0.1, 60.0, 0.2)
    assert URBAN.ghost_rate > 0.0
    # the other profiles have no ghosts, as before there were any
    assert all(PARAMS.noise[p].ghost_rate == 0.0 for p in ("none", "mild", "harsh"))


def test_urban_sees_60_m_misses_one_in_ten_and_puts_boxes_half_a_metre_off():
    near, far = car("near", 59.0), car("far", 61.0)
    seen = [o for f in frames(URBAN.model_copy(update={"ghost_rate": 0.0}), [near, far], 20000) for o in f]
    assert {o.track_id for o in seen} == {1}, "the car beyond 60 m is never seen"
    assert len(seen) / 20000 == pytest.approx(0.9, abs=0.01)
    assert statistics.pstdev(o.x - 59.0 for o in seen) == pytest.approx(0.5, rel=0.03)
    assert statistics.pstdev(o.y for o in seen) == pytest.approx(0.5, rel=0.03)
    assert statistics.fmean(o.x for o in seen) == pytest.approx(59.0, abs=0.02)
    assert sum(o.turn_signal is None for o in seen) / len(seen) == pytest.approx(0.3, abs=0.015)


def test_urban_delivers_each_frame_two_steps_later_with_the_stamp_it_was_seen_at():
    delay = Delay(URBAN.latency, STEP)
    out = [delay(stamp) for stamp in (10.0, 10.1, 10.2, 10.3)]
    assert out == [None, None, 10.0, 10.1]
    assert Delay(0.0, STEP)(5.0) == 5.0


def test_urban_ghosts_come_now_and_then_within_the_view_and_last_their_duration():
    n = 20000  # 2000 s of perception
    rng, ids, ghosts = random.Random(7), Ids(), Ghosts(URBAN, STEP)
    ego = (100.0, -50.0)
    lifetimes: dict[int, int] = {}
    for _ in range(n):
        for g in ghosts.frame(ego, URBAN.range, rng, ids):
            lifetimes[g.track_id] = lifetimes.get(g.track_id, 0) + 1
            assert g.object_class == "car" and g.turn_signal is None
            assert 0.0 <= g.v <= URBAN.ghost_max_speed
            # where it appeared is within the view; it may have moved out a little since
            reach = URBAN.range + URBAN.ghost_max_speed * URBAN.ghost_duration
            assert math.hypot(g.x - ego[0], g.y - ego[1]) <= reach
    expected = URBAN.ghost_rate * n * STEP  # 400 ghosts, Poisson: sd 20
    assert abs(len(lifetimes) - expected) < 4 * math.sqrt(expected)
    frames_each = round(URBAN.ghost_duration / STEP)
    assert sum(v == frames_each for v in lifetimes.values()) >= len(lifetimes) - 1  # the last may be cut short
    assert all(vid.startswith("ghost-") for vid in ids.ids)


def test_a_ghost_moves_straight_at_its_speed():
    noise = URBAN.model_copy(update={"ghost_rate": 1.0 / STEP, "ghost_duration": 1.0})  # one at once
    rng, ids, ghosts = random.Random(3), Ids(), Ghosts(noise, STEP)
    first = ghosts.frame((0.0, 0.0), 60.0, rng, ids)[0]
    later = next(g for g in ghosts.frame((0.0, 0.0), 60.0, rng, ids) if g.track_id == first.track_id)
    assert math.hypot(later.x - first.x, later.y - first.y) == pytest.approx(first.v * STEP)
    assert math.atan2(later.y - first.y, later.x - first.x) == pytest.approx(first.yaw, abs=1e-9) or first.v == 0


def test_the_same_seed_gives_the_same_frames_and_another_seed_others():
    truth = [car(f"c{i}", 10.0 * i, 3.0) for i in range(8)]
    a, b, c = (frames(URBAN, truth, 300, seed) for seed in (5, 5, 6))
    assert a == b
    assert a != c


@pytest.mark.parametrize("profile", ["none", "mild", "harsh"])
def test_a_profile_without_ghosts_draws_what_it_drew_before_there_were_any(profile):
    noise = PARAMS.noise[profile]
    truth = [car(f"c{i}", 9.0 * i, -2.0) for i in range(12)]
    with_ghosts, alone = random.Random(11), random.Random(11)
    ghosts = Ghosts(noise, STEP)
    for _ in range(50):
        perceive(truth, (0.0, 0.0), noise, 80.0, with_ghosts, Ids())
        assert ghosts.frame((0.0, 0.0), 80.0, with_ghosts, Ids()) == []
        perceive(truth, (0.0, 0.0), noise, 80.0, alone, Ids())
    assert with_ghosts.getstate() == alone.getstate()
