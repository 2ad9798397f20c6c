"""The viewer channels (giveway.record.visual) decode with the Foxglove schemas they claim
and show what the messages say."""

import json

import foxglove.messages as fx
import jsonschema
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from giveway.record.visual import PLOT_SCHEMA, STATES, Visualizer, pick, stop_line_ends
from giveway.record.writer import visual_schema
from giveway.schemas.samples import versioned_samples

NS = 1_700_000_000_123_456_789


def decoder(schema: str):
    """The protobuf class of a Foxglove schema, from the descriptors the channel carries."""
    name, encoding, data = visual_schema(schema)
    assert (name, encoding) == (schema, "protobuf")
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(data).file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema))


@pytest.fixture
def samples():
    return versioned_samples()


def by_topic(visuals) -> dict:
    out: dict = {}
    for v in visuals:
        out.setdefault(v.topic, []).append(v)
    return out


def test_each_stream_makes_its_scene_and_it_decodes_with_foxglove_schemas(samples):
    viz, scene = Visualizer(), decoder("foxglove.SceneUpdate")
    (lanes,) = viz.visuals("map/lanes", samples["MapLanes", 1], NS)
    (stops,) = viz.visuals("map/stop_lines", samples["StopLines", 1], NS)
    assert viz.visuals("map/lanes", samples["MapLanes", 1], NS) == []  # a republish draws nothing
    drawn = scene.FromString(stops.data)
    ids = [e.id for e in drawn.entities]
    assert ids == [f"lane/{ln.id}" for ln in samples["MapLanes", 1].lanes] + [
        f"stop/{s.id}" for s in samples["StopLines", 1].stop_lines
    ]
    assert lanes.topic == stops.topic == "map" and drawn.entities[0].frame_id == "map"
    assert drawn.entities[0].timestamp.seconds == NS // 10**9 and drawn.entities[0].timestamp.nanos == NS % 10**9

    (ego,) = viz.visuals("ego/state", samples["EgoState", 1], NS)
    cube = scene.FromString(ego.data).entities[0].cubes[0]
    assert cube.size.x == pytest.approx(samples["EgoState", 1].dimensions.length)

    objects = samples["ObjectList", 1]
    (boxes,) = viz.visuals("perception/objects", objects, NS)
    shown = scene.FromString(boxes.data)
    assert [e.id for e in shown.entities] == [f"object/{o.track_id}" for o in objects.objects]
    assert shown.entities[0].texts[0].text == str(objects.objects[0].track_id)
    assert len(shown.deletions) == 1  # the objects of the step before go

    (lines,) = viz.visuals("prediction/objects", samples["PredictedObjects", 2], NS)
    drawn_modes = scene.FromString(lines.data).entities[0].lines
    modes = [m for p in samples["PredictedObjects", 2].objects for m in p.modes]
    assert len(drawn_modes) == len(modes)
    assert drawn_modes[0].points[-1].x == pytest.approx(modes[0].trajectory[-1, 1])


def test_decisions_and_states_go_to_the_log_when_they_change_and_to_the_plot(samples):
    viz, log = Visualizer(), decoder("foxglove.Log")
    viz.visuals("map/stop_lines", samples["StopLines", 1], NS)
    viz.visuals("ego/state", samples["EgoState", 1], NS)
    decision = samples["YieldDecision", 1]
    first = by_topic(viz.visuals("decision/yield", decision, NS))
    assert set(first) == {"decision", "log"}
    line = log.FromString(first["log"][0].data)
    assert line.name == "yield_decider" and decision.decision.kind in line.message
    assert set(by_topic(viz.visuals("decision/yield", decision, NS + 1))) == {"decision"}  # no change: no line

    state = samples["BehaviorState", 1]
    out = by_topic(viz.visuals("behavior/state", state, NS))
    assert set(out) == {"plot", "log"}
    row = json.loads(out["plot"][0].data)
    jsonschema.validate(row, PLOT_SCHEMA)
    assert row["state_code"] == STATES.index(state.state) and row["ego_speed"] == samples["EgoState", 1].speed
    assert row["decision"] == decision.decision.kind
    assert set(by_topic(viz.visuals("behavior/state", state, NS + 1))) == {"plot"}
    name, encoding, data = visual_schema(PLOT_SCHEMA["title"])
    assert encoding == "jsonschema" and json.loads(data) == PLOT_SCHEMA
    assert fx.Log.get_schema().name == "foxglove.Log"


def test_trajectories_are_thinned_evenly_and_stop_lines_lie_across_their_lane():
    assert pick(5, 12) == [0, 1, 2, 3, 4]
    thinned = pick(80, 12)
    assert len(thinned) == 12 and thinned[0] == 0 and thinned[-1] == 79
    (x0, y0), (x1, y1) = stop_line_ends(10.0, 5.0, 0.0)  # lane heading east: the line runs north-south
    assert (x0, x1) == (10.0, 10.0) and abs(y1 - y0) == pytest.approx(4.0)


def test_the_documented_layout_shows_the_channels_the_recorder_writes():
    import re
    from pathlib import Path

    layout = (Path(__file__).parents[2] / "docs" / "foxglove-layout.json").read_text()
    json.loads(layout)
    topics = set(re.findall(r'"/giveway/ego/viz/([a-z_]+)', layout))
    assert topics == {"map", "ego", "objects", "predictions", "decision", "log", "plot"}
    fields = set(re.findall(r'/giveway/ego/viz/plot\.([a-z_]+)', layout))
    assert fields and fields <= set(PLOT_SCHEMA["properties"])
