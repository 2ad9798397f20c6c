"""An ego track made ready to drive, and the open loop's agreement, on the Lanelet2 example
map with the hand-built recording."""

from pathlib import Path
from types import SimpleNamespace

import pytest

from giveway.replay import params as replay_params
from giveway.replay.case import ReplayError, crosses_a_line, prepare
from giveway.replay.summary import agreement
from giveway.replay.synth import EXAMPLE_MAIN, EXAMPLE_MINOR, yield_cross
from giveway.services.map import MapParams, load_map

EXAMPLE = Path(__file__).resolve().parents[2].parent / "shared" / "maps" / "lanelet2_mapping_example.osm"
pytestmark = pytest.mark.skipif(not EXAMPLE.is_file(), reason=f"the Lanelet2 example map belongs at {EXAMPLE}")


@pytest.fixture(scope="module")
def scene():
    lanes, stops = load_map(EXAMPLE, MapParams(lanelet2_origin=(49.0, 8.4))).to_messages()
    return yield_cross(lanes), lanes, stops


def test_the_human_track_is_matched_to_its_lanes_and_crosses_the_yield_line(scene):
    recording, lanes, stops = scene
    case = prepare(recording, 1, lanes, stops, replay_params.load())
    assert case.route == EXAMPLE_MINOR
    assert [ln.id for ln in case.lines] == ["stop:45014:45230"] and crosses_a_line(case)
    assert {"44968", "45088"} <= case.priority
    assert case.s0 == pytest.approx(0.0, abs=0.1) and case.end == pytest.approx(case.line.length - 1.0)
    assert case.lane_at(case.lines[0].s - 1.0) == "45014"
    # a priority car's route crosses no give-way line of its own
    main = prepare(recording, 2, lanes, stops, replay_params.load())
    assert main.route == EXAMPLE_MAIN and not crosses_a_line(main)
    with pytest.raises(ReplayError, match="track 99 is not in"):
        prepare(recording, 99, lanes, stops, replay_params.load())


def test_agreement_counts_waiting_for_a_crossing_car_and_going(scene):
    recording, lanes, stops = scene
    case = prepare(recording, 1, lanes, stops, replay_params.load())
    line = case.lines[0].s
    # standing 3 m before the line from t = 5 to 7 s (car 3 about to cross), then going
    t = [4.8, 5.0, 5.5, 6.0, 7.0, 7.5, 7.8]
    s = [line - 4.0, line - 3.0, line - 3.0, line - 3.0, line - 3.0, line - 2.0, line + 1.0]
    v = [1.0, 0.0, 0.0, 0.0, 0.0, 2.0, 4.0]
    kinds = ["yield", "yield", "yield", "clear", "yield", "clear", "clear"]
    drive = SimpleNamespace(t=t, s=s, v=v, decisions=kinds)
    wait, go = agreement(case, drive, recording, {3})
    car = recording.tracks[3]
    assert car.start <= 5.0  # the car is on its way while the human stands
    assert wait == [True, True, False, True] and go == [True]
