"""Turn indicators as evidence on the modes (services/prediction/signals.py) on hand-built lanes."""

import numpy as np
import pytest

from giveway.geometry import point_at
from giveway.schemas.v1 import TrackedObject
from giveway.services.prediction.params import PredictionParams
from giveway.services.prediction.predictor import Predictor, build_graph
from giveway.services.prediction.signals import SignalEvidence
from giveway.testing.prediction_scenes import t_junction

DT = 0.1
SPLIT = 140.0  # [m] where A ends and the T-junction's straight and right lanes begin


def straight_line():
    lanes = t_junction()
    return np.asarray(next(ln for ln in lanes.lanes if ln.id == "A").waypoints)[:, :2], lanes


def drive(signal, *, start=60.0, until=SPLIT - 2.0, speed=12.0, **overrides):
    """One car at constant speed along A towards the split, showing ``signal(s)`` at arc
    length s: [(s, probability of the right turn's modes)]. The car never turns, so only
    the indicator can tell its modes apart."""
    line, lanes = straight_line()
    params = PredictionParams(**overrides)
    predictor = Predictor(params, build_graph(lanes, None, params))
    s, out, k = start, [], 0
    while s < until:
        x, y, yaw = point_at(line, s)[0]
        obj = TrackedObject(
            track_id=3, x=x, y=y, yaw=yaw, v=speed, width=1.8, length=4.5, turn_signal=signal(s)
        )
        agent = predictor.step([obj], k * DT).agents[0]
        out.append((s, sum(m.probability for m in agent.modes if "Jr" in m.lane_ids)))
        s += speed * DT
        k += 1
    return out


def test_a_right_indicator_makes_the_right_turn_the_likely_mode_before_the_car_turns():
    on_at = SPLIT - 35.0  # within the lookahead of the split
    cycles = drive(lambda s: "right" if s >= on_at else "off")
    before = [p for s, p in cycles if s < on_at]
    assert before and all(0.2 < p < 0.8 for p in before)  # without evidence both stay possible
    # From 1 s of indicating on, until the car, still at 12 m/s 15 m before a curve for 8 m/s,
    # is plainly not braking for it (speed is evidence too).
    after = [p for s, p in cycles if on_at + 12.0 <= s <= SPLIT - 15.0]
    assert after and all(p > 0.95 for p in after), after


def test_the_indicator_moves_particles_only_within_the_lookahead():
    cycles = drive(lambda s: "right", until=SPLIT - 45.0)  # 40 m lookahead never reaches the split
    assert all(0.2 < p < 0.8 for _, p in cycles)


@pytest.mark.parametrize("signal", ["off", "hazard", "left"])
def test_no_evidence_leaves_the_prediction_as_without_an_indicator(signal):
    # "off" and hazard lights say nothing of a turn; "left" matches no mode here (a lane
    # change, or a turn the map does not hold), so it may not favour one mode over another.
    assert drive(lambda s: signal) == drive(lambda s: None)


def test_signal_mismatch_1_ignores_indicators():
    assert drive(lambda s: "right", signal_mismatch=1.0) == drive(lambda s: None)


def test_next_side_is_the_first_turning_lane_ahead_within_the_lookahead():
    _, lanes = straight_line()
    params = PredictionParams()
    graph = build_graph(lanes, None, params)
    evidence = SignalEvidence(graph, params.forward_heading, 40.0, 0.2)
    hyps = {h.lanes[1]: h for h in graph.hypotheses(graph.ids.index("A"), 200.0, bucket=10.0, max_modes=8)}
    right, straight = hyps[graph.ids.index("Jr")], hyps[graph.ids.index("Js")]
    assert evidence.next_side(right, SPLIT - 30.0) == -1
    assert evidence.next_side(right, SPLIT - 50.0) == 0  # beyond the lookahead
    assert evidence.next_side(straight, SPLIT - 30.0) == 0  # Js does not turn
    assert evidence.next_side(right, SPLIT + 1.0) == 0  # past the turn's start
