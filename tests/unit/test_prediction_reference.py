"""The vectorised core and the per-particle reference loop give the same output."""

import numpy as np
import pytest

from giveway.geometry import point_at
from giveway.schemas.v1 import TrackedObject
from giveway.services.prediction.params import PredictionParams
from giveway.services.prediction.predictor import Predictor, build_graph
from giveway.services.prediction.reference import ReferencePredictor
from giveway.testing.prediction_scenes import GridTraffic, grid_map, stop_lines_at, t_junction


def test_core_matches_reference_loop():
    lanes = grid_map(4, spacing=80.0)
    stops = stop_lines_at(lanes, [ln.id for ln in lanes.lanes if not ln.is_junction][::3])
    params = PredictionParams(seed=3, particles=20)
    core = Predictor(params, build_graph(lanes, stops, params))
    ref = ReferencePredictor(params, build_graph(lanes, stops, params))
    traffic = GridTraffic(lanes, 25, seed=4)
    compared = 0
    for k in range(25):
        objects = traffic.objects(0.1 * k).objects
        a, b = core.step(objects, 0.1 * k), ref.step(objects, 0.1 * k)
        assert a.rejected == b.rejected
        for x, y in zip(a.agents, b.agents, strict=True):
            assert x.track_id == y.track_id and x.lane_ids == y.lane_ids
            assert [(m.kind, m.lane_ids) for m in x.modes] == [
                (m.kind, m.lane_ids) for m in y.modes
            ]
            np.testing.assert_allclose(
                [m.probability for m in x.modes], [m.probability for m in y.modes], atol=1e-9
            )
            for m, n in zip(x.modes, y.modes, strict=True):
                diff = m.trajectory - n.trajectory
                diff[..., 3] = (diff[..., 3] + np.pi) % (2 * np.pi) - np.pi
                assert np.abs(diff).max() < 1e-6
                compared += 1
    assert compared > 200
    assert any(m.kind == "stop" for ag in a.agents for m in ag.modes)
    assert any(len(ag.modes) > 1 for ag in a.agents)


def test_core_matches_reference_when_no_particle_fits():
    """A speed jump no particle can follow underflows every weight: both fall back to equal
    weights (so a mode's probability is its share of the particles) and still agree."""
    lanes = grid_map(3, spacing=80.0)
    params = PredictionParams(seed=5, particles=20)
    core = Predictor(params, build_graph(lanes, None, params))
    ref = ReferencePredictor(params, build_graph(lanes, None, params))
    traffic = GridTraffic(lanes, 8, seed=6)
    for k in range(4):
        objects = traffic.objects(0.1 * k).objects
        if k >= 2:
            objects = [o.model_copy(update={"v": o.v + 60.0}) for o in objects]
        a, b = core.step(objects, 0.1 * k), ref.step(objects, 0.1 * k)
        assert [x.track_id for x in a.agents] == [y.track_id for y in b.agents] and len(a.agents) == 8
        for x, y in zip(a.agents, b.agents, strict=True):
            probs = [m.probability for m in x.modes]
            np.testing.assert_allclose(probs, [m.probability for m in y.modes], atol=1e-9)
            assert sum(probs) == pytest.approx(1.0)
            if k >= 2:
                shares = np.array(probs) * params.particles
                np.testing.assert_allclose(shares, np.round(shares), atol=1e-9)
            for m, n in zip(x.modes, y.modes, strict=True):
                diff = m.trajectory - n.trajectory
                diff[..., 3] = (diff[..., 3] + np.pi) % (2 * np.pi) - np.pi
                assert np.abs(diff).max() < 1e-6


def test_core_and_reference_agree_on_a_standing_car_before_a_split():
    """A car standing 10 m before the T-junction's split with a stop line ahead: modes that
    no particle holds move at its observed 0 m/s, which the reference's speed profile must
    not divide by (it did: ZeroDivisionError)."""
    lanes = t_junction()
    stops = stop_lines_at(lanes, ["A"])
    params = PredictionParams(particles=4, rejuvenation=0.0)
    core = Predictor(params, build_graph(lanes, stops, params))
    ref = ReferencePredictor(params, build_graph(lanes, stops, params))
    line = np.asarray(next(ln for ln in lanes.lanes if ln.id == "A").waypoints)[:, :2]
    x, y, yaw = point_at(line, 130.0)[0]
    objects = [TrackedObject(track_id=1, x=x, y=y, yaw=yaw, v=0.0, width=1.8, length=4.5)]
    for k in range(5):
        a, b = core.step(objects, 0.1 * k), ref.step(objects, 0.1 * k)
        modes = list(zip(a.agents[0].modes, b.agents[0].modes, strict=True))
        assert len(modes) > 1
        for m, n in modes:
            assert m.kind == n.kind and abs(m.probability - n.probability) < 1e-9
            diff = m.trajectory - n.trajectory
            diff[..., 3] = (diff[..., 3] + np.pi) % (2 * np.pi) - np.pi
            assert np.abs(diff).max() < 1e-6
