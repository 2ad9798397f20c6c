"""``giveway demo --record demo.mcap`` and ``giveway play ... --lockstep --compare``: the
recording holds every stream with its schema and every message the run had; played in
lockstep against freshly started services it gives the recorded answers exactly, and a
changed decider parameter is reported as differences."""

import json
import struct
import subprocess
import sys
from pathlib import Path

import jsonschema
import msgpack
import pytest
from conftest import as_json
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from giveway.record.channels import MESSAGE_ENCODING, SCHEMA_ENCODING, schema_name, stream_of_key
from giveway.record.figure import DPI, SIZE
from giveway.record.reader import read
from giveway.schemas import KeySpace
from giveway.sim import closed_loop, scenarios
from giveway.sim.stack import Stack

pytestmark = pytest.mark.slow
KEYS = KeySpace("ego")
SCENARIO, EPISODE_SEED = "roundabout", 1002  # the demo's default: --episode 2 --seed 1
VIZ = "/giveway/ego/viz/"
STREAM_KEYS = {
    KEYS.stream(p) for p in ("map/lanes", "map/stop_lines", "ego/state", "ego/route", "perception/objects",
                             "prediction/objects", "decision/yield", "behavior/state")
} | {KEYS.diagnostics(s) for s in ("map", "prediction", "yield_decider", "fsm", "sim_bridge")}


def giveway(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "giveway.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> tuple[Path, Path, str]:
    """(the recording, the decisions as JSON lines, the demo's output) of one demo run."""
    tmp = tmp_path_factory.mktemp("demo")
    done = giveway("demo", "--record", "demo.mcap", "--record", "decisions.jsonl", "--logs", "logs",
                   "--report", "report", cwd=tmp)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return tmp / "demo.mcap", tmp / "decisions.jsonl", done.stdout


def test_the_recording_has_every_stream_with_its_schema(demo):
    mcap, _, out = demo
    with mcap.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    channels = {c.topic: c for c in summary.channels.values() if not c.topic.startswith(VIZ)}
    assert set(channels) == STREAM_KEYS  # and no rejected channel
    for topic, channel in channels.items():
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == MESSAGE_ENCODING
        assert (schema.encoding, schema.name) == (SCHEMA_ENCODING, schema_name(stream_of_key(topic)))
        assert summary.statistics.channel_message_counts[channel.id] > 0
    assert metadata["giveway.recording"]["dropped"] == "0"
    assert metadata["giveway.recording"]["rejected"] == "0"
    assert "(dropped 0, rejected 0)" in out


def test_every_message_validates_with_its_channel_schema_and_the_counts_match_the_run(demo):
    mcap, jsonl, out = demo
    validators, seen = {}, {}
    with mcap.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.topic.startswith(VIZ):
                continue
            if schema.id not in validators:
                validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            validators[schema.id].validate(as_json(msgpack.unpackb(message.data)))
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
    recorded = read(mcap)  # and every one decodes with giveway's own model of its stream
    assert len(recorded) == sum(seen.values())
    for topic, n in seen.items():
        assert f"  {topic}: {n}\n" in out  # what the demo said it recorded
    # every decision the demo received is in the recording, in the same order and none
    # between them left out; the recorder listens before the demo's link and stops after it,
    # so it may have more at either end (an answer to the last step arriving after the link
    # closed is recorded only)
    lines = [json.loads(line)["message"] for line in jsonl.read_text().splitlines()]
    decisions = [r.envelope.message.model_dump(mode="json") for r in recorded if r.stream.path == "decision/yield"]
    assert len(lines) > 100 and len(decisions) >= len(lines)
    first = decisions.index(lines[0])
    assert decisions[first : first + len(lines)] == lines
    # each of the episode's steps: one ObjectList, one EgoState, answered by one decision
    steps = int(out.split("pipeline round trip per step")[1].split(" over ")[1].split(" steps")[0])
    live = [r for r in recorded if r.stream.path == "perception/objects"][-steps:]
    stamps = [r.envelope.stamp for r in live]
    assert all(abs(b - a - 0.1) < 1e-6 for a, b in zip(stamps, stamps[1:], strict=False))
    answered = {round(r.envelope.message.source_stamp, 6) for r in recorded if r.stream.path == "decision/yield"}
    assert {round(s, 6) for s in stamps} <= answered
    egos = {round(r.envelope.stamp, 6) for r in recorded if r.stream.path == "ego/state"}
    assert {round(s, 6) for s in stamps} <= egos


def test_the_report_is_the_explaining_figure_as_a_png_of_the_expected_size(demo):
    png = demo[0].parent / "report" / f"{SCENARIO}-{EPISODE_SEED}.png"
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    assert (width, height) == (int(SIZE[0] * DPI), int(SIZE[1] * DPI))
    assert len(data) > 50_000  # drawn, not blank
    assert f"explaining figure: {png}" in demo[2]


def protobuf_class(schema):
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def test_the_viewer_channels_decode_with_the_schemas_they_claim_and_follow_the_streams(demo):
    mcap = demo[0]
    counts, classes, kinds = {}, {}, set()
    with mcap.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            topic = channel.topic
            counts[topic] = counts.get(topic, 0) + 1
            if not topic.startswith(VIZ):
                continue
            if channel.message_encoding == "protobuf":
                assert schema.encoding == "protobuf" and schema.name in ("foxglove.SceneUpdate", "foxglove.Log")
                if schema.id not in classes:
                    classes[schema.id] = protobuf_class(schema)
                decoded = classes[schema.id].FromString(message.data)
                if schema.name == "foxglove.SceneUpdate":
                    assert all(e.frame_id == "map" for e in decoded.entities)
            else:
                assert (channel.message_encoding, schema.encoding) == ("json", "jsonschema")
                row = json.loads(message.data)
                jsonschema.validate(row, json.loads(schema.data))
                kinds.add(row["decision"])
    viz = {t.removeprefix(VIZ): n for t, n in counts.items() if t.startswith(VIZ)}
    assert set(viz) == {"map", "ego", "objects", "predictions", "decision", "log", "plot"}
    assert viz["ego"] == counts[KEYS.stream("ego/state")]
    assert viz["objects"] == counts[KEYS.stream("perception/objects")]
    assert viz["predictions"] == counts[KEYS.stream("prediction/objects")]
    assert viz["plot"] == counts[KEYS.stream("behavior/state")]
    assert viz["map"] == 2  # lanes, then stop lines; the republishes draw nothing new
    assert {"yield", "clear", "committed"} <= kinds


def _play(mcap: Path, tmp: Path, decider_sets: tuple[str, ...] = ()) -> tuple[subprocess.CompletedProcess, dict]:
    """``giveway play --lockstep --compare`` against freshly started services on the demo's map."""
    sc = scenarios.build(SCENARIO, tmp / "work", EPISODE_SEED)
    settings = closed_loop.load().flags()
    settings["decider"] = (*settings.get("decider", ()), *[a for s in decider_sets for a in ("--set", s)])
    report = tmp / "compare.json"
    with Stack(tmp / "logs", settings=settings) as stack:
        endpoint = stack.start(sc.net)
        done = giveway("play", str(mcap), "--streams", "perception/objects,ego/state,ego/route", "--lockstep",
                       "--compare", "--json", str(report), "--connect", endpoint,
                       # five processes start on a machine that may be loaded: as long as they take
                       "--startup-timeout", "240", cwd=tmp, timeout=600)
        dead = stack.dead()
    assert not dead, dead
    assert report.is_file(), done.stdout[-3000:] + done.stderr[-3000:]
    return done, json.loads(report.read_text())


def test_play_in_lockstep_reproduces_the_recorded_answers_exactly(demo, tmp_path: Path):
    done, report = _play(demo[0], tmp_path)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert report["differences"] == 0 and report["items"] == []
    assert report["compared"] > 600  # a decision and a behaviour state per step of the episode
    assert "(0 unanswered)" in done.stdout


def test_play_reports_a_changed_decider_parameter_as_differences(demo, tmp_path: Path):
    # both sides of the merge window: the first yield the recording has is then answered otherwise
    done, report = _play(demo[0], tmp_path, ("follow_time_threshold=1.2", "follow_lead_time_threshold=1.2"))
    assert done.returncode == 1, done.stdout[-3000:] + done.stderr[-3000:]
    assert report["differences"] > 0 and len(report["items"]) == report["differences"]
    changed = [i for i in report["items"] if i["stream"] == "decision/yield"]
    assert changed, report["items"][:3]
    first = changed[0]
    assert first["recorded"].startswith("yield (agent ") and first["now"] != first["recorded"]
    assert first["text"].startswith(f"t = {first['t']:.1f} s: decision/yield recorded yield")
    assert first["text"] in done.stdout
