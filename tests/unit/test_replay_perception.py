"""What the pipeline sees of a recording through a noise profile, and the replay's decision
lines: pure, seeded."""

import pytest

from giveway.replay.decisions import line
from giveway.replay.perception import GHOST_IDS, RecordedPerception, run_seed
from giveway.schemas.v1 import Clear, TrackedObject, YieldDecision
from giveway.sim.params import load as sim_load
from giveway.sim.warmup import WARMUP_LEAD

NOISE = sim_load().noise
OTHERS = [
    TrackedObject(track_id=7, x=10.0, y=0.0, yaw=0.0, v=5.0, length=4.5, width=1.8),
    TrackedObject(track_id=9, x=400.0, y=0.0, yaw=0.0, v=5.0, length=4.5, width=1.8),
]


def frames(profile: str, seed: int, n: int = 40):
    view = RecordedPerception(NOISE[profile], fov=150.0, seed=seed, step=0.1)
    return [view.observe(10.0 + 0.1 * k, OTHERS, (0.0, 0.0)) for k in range(n)]


def test_the_same_seed_sees_the_same_and_another_does_not() -> None:
    assert frames("urban", 3) == frames("urban", 3)
    assert frames("urban", 3) != frames("urban", 4)
    assert run_seed(1, 7) != run_seed(1, 8) != run_seed(2, 7)


def test_the_profile_applies_range_latency_errors_and_ghosts() -> None:
    seen = frames("urban", 5, n=200)
    lag = round(NOISE["urban"].latency / 0.1)
    assert all(f is None for f in seen[:lag]) and all(f is not None for f in seen[lag:])
    ids = {o.track_id for f in seen[lag:] for o in f.objects}
    assert 9 not in ids  # 400 m away: beyond the profile's range
    assert 7 in ids and any(i >= GHOST_IDS for i in ids)  # the recorded id kept; ghosts above
    xs = [o.x for f in seen[lag:] for o in f.objects if o.track_id == 7]
    assert len(set(xs)) > 1 and all(abs(x - 10.0) < 5.0 for x in xs)


def test_none_delays_nothing_and_keeps_every_vehicle_in_range() -> None:
    seen = frames("none", 1, n=5)
    assert [f.stamp for f in seen] == pytest.approx([10.0, 10.1, 10.2, 10.3, 10.4])
    assert all([(o.track_id, o.x) for o in f.objects] == [(7, 10.0)] for f in seen)


def test_a_decision_line_names_its_run_and_the_recordings_time() -> None:
    msg = YieldDecision(stamp=1.0, source_stamp=300.0 + WARMUP_LEAD + 12.5, source_seq=3,
                        decision=Clear(stop_line="s", distance_to_stop_line=4.0))
    got = line(msg, (7, 300.0))
    assert got["track"] == 7 and got["t"] == pytest.approx(12.5) and got["message"]["decision"]["kind"] == "clear"
    assert line(msg, None)["track"] is None
