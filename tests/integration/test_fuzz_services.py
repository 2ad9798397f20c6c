"""Bad input against every subscriber (and queryable) of every service, over real Zenoh.

Each service runs as a real process behind a real router. A raw Zenoh session publishes
crafted bytes on the exact stream keys: hypothesis mutations of the sample envelopes
(wrong versions, NaN/inf, wrong types, missing/extra keys, oversized arrays), raw random
bytes, payloads over the stream's byte limit, another schema on the key, and duplicate /
out-of-order sequence numbers. Every crafted message is checked locally to be invalid, so
the service must reject each one, with the decoder's reason, on Diagnostics; it must stay
alive and still answer valid input; and no output may carry the source_seq of an invalid
message.
"""

import copy
import itertools
import math
import threading
import time
from collections import Counter
from collections.abc import Callable

import annotated_types
import msgpack
import numpy as np
import pytest
import zenoh
from conftest import REPO, wait_until
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from giveway.runtime.config import RuntimeConfig, zenoh_config
from giveway.schemas import STREAMS, KeySpace, SchemaError, decode, decode_envelope, encode, v1, v2, v3
from giveway.schemas.registry import MODELS, QUERIES, schema_of
from giveway.schemas.samples import samples, versioned_samples
from giveway.schemas.v1 import Diagnostics, YieldDecision
from giveway.schemas.v3 import PredictedObjects

KEYS = KeySpace("ego")
SOURCE = "fuzzer"
EXAMPLES = 30
# Diagnostics keeps the latest 100 rejections of a service: one stream's batch must fit.
assert EXAMPLES + 40 < 100

FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,
    derandomize=True,  # CI reruns the same inputs; a failure names a reproducible one
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.filter_too_much,
        HealthCheck.data_too_large,
    ],
)

BAD_VALUES = [
    math.nan,
    math.inf,
    -math.inf,
    "not-a-number",
    None,
    {"k": 1},
    [],
    [1.0, "x"],
    2**63,
    -(2**63),
    b"\x00\xff",
    True,
    -1e300,
    1e300,
]


def envelope(model: BaseModel, seq: int) -> dict:
    return msgpack.unpackb(encode(model, seq=seq, source=SOURCE), raw=False)


def pack(body: object) -> bytes:
    return msgpack.packb(body, use_bin_type=True)


def reason_if_invalid(data: bytes, model: type[BaseModel], max_bytes: int) -> str | None:
    """The decoder's reason for rejecting ``data``, None if valid; other exceptions are bugs."""
    try:
        decode_envelope(data, model, max_bytes=max_bytes)
    except SchemaError as exc:
        return str(exc)[:1000]
    return None


def leaves(obj: object, path: tuple = ()) -> list[tuple]:
    if isinstance(obj, dict):
        return [p for k, v in obj.items() for p in leaves(v, (*path, k))] or [path]
    if isinstance(obj, list):
        return [p for i, v in enumerate(obj) for p in leaves(v, (*path, i))] or [path]
    return [path]


def replace(obj: object, path: tuple, value: object) -> None:
    for part in path[:-1]:
        obj = obj[part]  # type: ignore[index]
    obj[path[-1]] = value  # type: ignore[index]


def list_limits(model: type[BaseModel]) -> dict[str, int]:
    """Top-level list fields and their max_length: arrays one longer than that are 'huge'."""
    out = {}
    for name, info in model.model_fields.items():
        for meta in info.metadata:
            if isinstance(meta, annotated_types.MaxLen):
                out[name] = meta.max_length
    return out


def invalid_strategy(
    model: type[BaseModel], max_bytes: int, base: dict
) -> st.SearchStrategy[bytes]:
    """Bytes that the decoder must reject, built around the valid envelope ``base``."""

    def mutated(fn):
        def build(*args):
            body = copy.deepcopy(base)
            fn(body, *args)
            return pack(body)

        return build

    def set_key(key):
        return lambda body, value: body.__setitem__(key, value)

    payload_leaves = [("payload", *p) for p in leaves(base["payload"])]
    other_schemas = [n for n in MODELS if n != model.__name__] + ["NoSuchSchema"]
    _, major, _ = schema_of(model)
    limits = {k: n for k, n in list_limits(model).items() if base["payload"].get(k)}

    def huge(body, field):
        body["payload"][field] = body["payload"][field][:1] * (limits[field] + 1)

    def drop(body, key):
        del body[key]

    strategies = [
        st.binary(max_size=256),
        st.builds(
            mutated(set_key("version")),
            st.one_of(
                st.tuples(st.integers(-3, 9).filter(lambda m: m != major), st.integers(0, 9)).map(list),
                st.lists(st.integers(0, 3), max_size=4).filter(lambda v: len(v) != 2),
                st.sampled_from([None, "1.0", [1.0, 0], [True, 0], [1, "0"], {"major": 1}]),
            ),
        ),
        st.builds(
            mutated(set_key("stamp")),
            st.sampled_from([math.nan, math.inf, -math.inf, "12.5", None, [1.0]]),
        ),
        st.builds(mutated(set_key("seq")), st.sampled_from([-1, 1.5, "7", None, [3]])),
        st.builds(mutated(set_key("source")), st.sampled_from(["", 3, None, b"bytes"])),
        st.builds(mutated(set_key("schema")), st.sampled_from(other_schemas)),
        st.builds(mutated(drop), st.sampled_from(sorted(base))),
        st.builds(
            mutated(lambda body, key: body.__setitem__(key, 1)),
            st.text(min_size=1, max_size=6).filter(lambda k: k not in base),
        ),
        st.builds(mutated(set_key("payload")), st.sampled_from([None, [], "payload", 7, b"\x00"])),
        st.builds(
            mutated(lambda body, path, value: replace(body, path, value)),
            st.sampled_from(payload_leaves),
            st.sampled_from(BAD_VALUES),
        ),
    ]
    if limits:
        strategies.append(st.builds(mutated(huge), st.sampled_from(sorted(limits))))
    return st.one_of(strategies).filter(
        lambda data: reason_if_invalid(data, model, max_bytes) is not None
    )


# Finite but nasty numbers: valid on the wire, hard on arithmetic (overflow to inf, 0/0, underflow).
EXTREME = st.sampled_from(
    [0.0, -0.0, 5e-324, 1e-300, -1e-300, 1e300, -1e300, 1.7e308, -1.7e308, 1e15, -1e15]
)
NUMBER = st.one_of(st.floats(-200.0, 200.0), EXTREME)


def positive(upper: float) -> st.SearchStrategy[float]:
    return st.one_of(
        st.floats(0.0, upper, exclude_min=True), st.sampled_from([5e-324, 1e-300, upper])
    )


TRACKED = st.builds(
    v1.TrackedObject,
    track_id=st.one_of(st.integers(0, 4), st.just(2**31 - 1)),
    x=NUMBER,
    y=NUMBER,
    z=NUMBER,
    yaw=NUMBER,
    v=st.one_of(st.floats(-5.0, 100.0), st.sampled_from([-5.0, 0.0, 100.0])),
    width=positive(5.0),
    length=positive(30.0),
    height=positive(6.0),
    object_class=st.sampled_from(["car", "pedestrian", "unknown"]),
)
OBJECT_LISTS = st.builds(v1.ObjectList, stamp=st.just(0.0), objects=st.lists(TRACKED, max_size=12))


@st.composite
def predicted_object(draw) -> v2.PredictedObject:
    weights = draw(
        st.lists(st.sampled_from([1.0, 2.0, 5e-324, 1e-12, 7.0]), min_size=1, max_size=4)
    )
    points = st.tuples(
        st.one_of(st.floats(0.0, 20.0), EXTREME.map(abs)), NUMBER, NUMBER, NUMBER, NUMBER
    )
    modes = [
        v2.Mode(
            kind=draw(st.sampled_from(["forward", "left", "right", "stop", "constant_velocity"])),
            probability=w / sum(weights),
            lane_ids=draw(st.lists(st.sampled_from(["a", "b", "zz"]), max_size=3)),
            # v2 points are in time order
            trajectory=np.array(sorted(draw(st.lists(points, min_size=1, max_size=8))), dtype=float),
        )
        for w in weights
    ]
    return v2.PredictedObject(
        object=draw(TRACKED),
        lane_ids=draw(st.lists(st.sampled_from(["a", "b", "zz"]), max_size=3)),
        modes=modes,
    )


PREDICTIONS = st.builds(
    v2.PredictedObjects,
    stamp=st.just(0.0),
    source_stamp=st.just(0.0),
    source_seq=st.just(0),
    objects=st.lists(predicted_object(), max_size=6),
).map(v3.from_v2)  # drawn agent by agent, sent as the pipeline's v3
STOP_LINE = st.sampled_from(["stop:a", "nope"])
DECISIONS = st.builds(
    v1.YieldDecision,
    stamp=st.just(0.0),
    source_stamp=st.just(0.0),
    source_seq=st.just(0),
    decision=st.one_of(
        st.builds(v1.NoYieldArea, horizon=EXTREME.map(abs)),
        st.builds(
            v1.Clear,
            stop_line=STOP_LINE,
            stop_line_kind=st.sampled_from(["yield", "stop", "traffic_light", "all_way_stop"]),
            distance_to_stop_line=NUMBER,
        ),
        st.builds(
            v1.Yield,
            stop_line=STOP_LINE,
            distance_to_stop_line=NUMBER,
            yield_to=st.lists(st.integers(0, 9)),
            min_ttc=st.one_of(st.none(), EXTREME.map(abs)),
            held=st.booleans(),
            reason=st.text(max_size=20),
        ),
        st.builds(
            v1.Committed,
            stop_line=STOP_LINE,
            distance_to_stop_line=NUMBER,
            pass_judge_distance=EXTREME.map(abs),
        ),
        st.builds(
            v1.FailSafe,
            reason=st.just("fuzz"),
            stop_line=st.one_of(st.none(), STOP_LINE),
            distance_to_stop_line=st.one_of(st.none(), NUMBER),
        ),
    ),
    leader=st.one_of(
        st.none(), st.builds(v1.Leader, track_id=st.integers(0, 9), gap=NUMBER, speed=NUMBER)
    ),
)
EGO_STATES = st.builds(
    v1.EgoState,
    stamp=st.just(0.0),
    pose=st.builds(v1.Pose, x=NUMBER, y=NUMBER, yaw=NUMBER),
    speed=st.one_of(st.floats(-5.0, 100.0), st.sampled_from([-5.0, 0.0, 1e-300, 100.0])),
    acceleration=st.one_of(st.floats(-30.0, 30.0), st.sampled_from([-30.0, 30.0])),
    dimensions=st.builds(
        v1.Dimensions, length=positive(30.0), width=positive(5.0), height=positive(6.0)
    ),
)


class Observer:
    """A raw Zenoh session: publishes bytes on stream keys, collects Diagnostics and outputs."""

    def __init__(self, endpoint: str) -> None:
        self.session = zenoh.open(zenoh_config(RuntimeConfig(connect=[endpoint])))
        self.lock = threading.Lock()
        self.diags: dict[str, list[Diagnostics]] = {}
        self.outputs: dict[str, list[BaseModel]] = {}
        self.bad_outputs: list[str] = []
        self._subs = [self.session.declare_subscriber(KEYS.all_diagnostics(), self._on_diag)]
        self._seq = itertools.count(int(time.time() * 1000))

    def seq(self) -> int:
        return next(self._seq)

    def _on_diag(self, sample: zenoh.Sample) -> None:
        msg = decode(sample.payload.to_bytes(), Diagnostics)
        with self.lock:
            self.diags.setdefault(msg.service, []).append(msg)

    def watch(self, path: str) -> None:
        stream = STREAMS[path]

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                msg = decode(sample.payload.to_bytes(), stream.model)
            except SchemaError as exc:  # a service publishing invalid data is itself a failure
                with self.lock:
                    self.bad_outputs.append(f"{path}: {exc}")
                return
            with self.lock:
                self.outputs.setdefault(path, []).append(msg)

        self._subs.append(self.session.declare_subscriber(KEYS.stream(stream), on_sample))

    def put(self, path: str, data: bytes) -> None:
        self.session.put(
            KEYS.stream(STREAMS[path]), data, congestion_control=zenoh.CongestionControl.BLOCK
        )

    def latest(self, service: str) -> Diagnostics | None:
        with self.lock:
            got = self.diags.get(service)
            return got[-1] if got else None

    def counter(self, service: str, name: str) -> int:
        d = self.latest(service)
        return 0 if d is None else d.counters.get(name, 0)

    def seqs_of(self, path: str) -> list[int | None]:
        with self.lock:
            return [m.source_seq for m in self.outputs.get(path, [])]

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self.session.close()


class ServiceUnderFuzz:
    """One service process, the observer and the bookkeeping of what was sent to it."""

    def __init__(self, observer: Observer, proc, processes, service: str) -> None:
        self.obs = observer
        self.proc = proc
        self.processes = processes
        self.service = service
        self.last_valid_seq: dict[str, int] = {}
        self.invalid_tags: set[int] = set()

    def alive(self) -> None:
        assert self.proc.poll() is None, (
            f"{self.service} died:\n{self.processes.log_of(self.proc)[-3000:]}"
        )

    def send_valid(self, path: str, model: BaseModel) -> int:
        seq = self.obs.seq()
        self.obs.put(path, encode(model, seq=seq, source=SOURCE))
        self.last_valid_seq[path] = seq
        return seq

    def probe(self, valid: dict[str, Callable[[], BaseModel]]) -> None:
        """Send valid messages until the service has counted one on every stream (it subscribed)."""

        def all_received() -> bool:
            self.alive()
            missing = [p for p in valid if self.obs.counter(self.service, f"received/{p}") == 0]
            for path in missing:
                self.send_valid(path, valid[path]())
            return not missing

        assert wait_until(all_received, timeout=20.0, interval=0.3), (
            f"{self.service} never counted input on every stream: {self.obs.latest(self.service)}"
        )
        for path in valid:
            assert self.obs.counter(self.service, f"rejected/{path}") == 0, self.obs.latest(
                self.service
            )

    def fuzz(self, path: str, base_model: BaseModel, tag: str | None = None) -> None:
        """Invalid messages (hypothesis-made and fixed), duplicate/out-of-order seqs on ``path``."""
        stream = STREAMS[path]
        model = stream.model
        expected: list[str] = []

        def send(data: bytes) -> None:
            reason = reason_if_invalid(data, model, stream.max_bytes)
            assert reason is not None, "the fuzzer built a valid message"
            self.obs.put(path, data)
            expected.append(reason)

        def base_envelope() -> dict:
            body = envelope(base_model, self.obs.seq())
            if tag is not None:
                body["payload"][tag] = self.obs.seq()
                self.invalid_tags.add(body["payload"][tag])
            return body

        @FUZZ
        @given(data=st.deferred(lambda: invalid_strategy(model, stream.max_bytes, base_envelope())))
        def hypothesis_inputs(data: bytes) -> None:
            send(data)

        hypothesis_inputs()

        # Fixed cases the random ones may miss.
        body = base_envelope()
        floats = [p for p in leaves(body["payload"]) if isinstance(_get(body["payload"], p), float)]
        for bad in (math.nan, math.inf, -math.inf):
            nan_body = copy.deepcopy(body)
            replace(nan_body["payload"], floats[0], bad)
            send(pack(nan_body))
        for version in ([stream.major + 1, 0], [0, 0], [stream.major]):
            send(pack({**body, "version": version}))
        other = next(m for name, m in samples().items() if name != model.__name__)
        send(encode(other, seq=self.obs.seq(), source=SOURCE))
        send(b"")
        send(b"\xc1" * 64)  # a byte msgpack never uses
        if stream.max_bytes <= 8 << 20:
            send(b"\x80" + b"\x00" * stream.max_bytes)
        for field, limit in list_limits(model).items():
            if body["payload"].get(field):
                huge = copy.deepcopy(body)
                huge["payload"][field] = huge["payload"][field][:1] * (limit + 1)
                send(pack(huge))

        # The valid message accepted during the probe, again, and one seq below it.
        last = self.last_valid_seq[path]
        for seq, why in ((last, "duplicate"), (last - 1, "out of order; 1 of 3 in order below it so far, "
                                                        "then taken as a new count")):
            dup = msgpack.unpackb(encode(base_model, seq=seq, source=SOURCE), raw=False)
            if tag is not None:
                dup["payload"][tag] = self.obs.seq()
                self.invalid_tags.add(dup["payload"][tag])
            self.obs.put(path, pack(dup))
            expected.append(f"seq {seq} from {SOURCE} is not above {last} ({why})")

        assert len(expected) < 100
        name = f"rejected/{path}"
        assert wait_until(
            lambda: self.obs.counter(self.service, name) >= len(expected), timeout=15.0
        ), (
            f"{self.service} counted {self.obs.counter(self.service, name)} of {len(expected)} "
            f"rejections on {path}"
        )
        self.alive()
        snap = self.obs.latest(self.service)
        assert snap.counters[name] == len(expected), (
            f"{path}: {snap.counters[name]} rejections for {len(expected)}"
        )
        reported = [r.reason for r in snap.rejections if r.stream == path]
        assert Counter(reported) == Counter(expected), (
            f"{path}: reported reasons differ:\n"
            + "\n".join(sorted(set(reported) ^ set(expected))[:10])
        )

    def extremes(
        self,
        path: str,
        messages: st.SearchStrategy,
        out_path: str,
        *,
        tag: str | None = None,
        before: tuple[str, st.SearchStrategy] | None = None,
        fixed: tuple[tuple[BaseModel, BaseModel | None], ...] = (),
    ) -> set[int]:
        """Schema-valid messages with extreme values: each answered on ``out_path``, no crash.

        ``fixed`` (message, message to send on ``before[0]`` first) go out ahead of the
        hypothesis ones: known triggers, since a stochastic core may miss random ones.
        """
        stamps = itertools.count(10_000)
        wanted: list[tuple[int, BaseModel]] = []

        def send(msg: BaseModel, pre: BaseModel | None) -> None:
            stamp = float(next(stamps))
            if pre is not None:
                self.send_valid(before[0], pre.model_copy(update={"stamp": stamp}))
            update = {"stamp": stamp}
            if tag is not None:
                update |= {"source_stamp": stamp, tag: self.obs.seq()}
            msg = msg.model_copy(update=update)
            seq = self.send_valid(path, msg)
            key = getattr(msg, tag) if tag else seq
            wanted.append((key, msg))
            # One at a time: a service that is busy answers only the newest input
            # (latest-only subscriptions), and every one of these must be answered.
            wait_until(lambda: key in set(self.obs.seqs_of(out_path)), timeout=5.0)

        for msg, pre in fixed:
            send(msg, pre)

        @FUZZ
        @given(msg=messages, pre=before[1] if before else st.none())
        def valid_inputs(msg: BaseModel, pre: BaseModel | None) -> None:
            send(msg, pre)

        valid_inputs()

        def missing() -> list[tuple[int, BaseModel]]:
            got = set(self.obs.seqs_of(out_path))
            return [(k, m) for k, m in wanted if k not in got]

        def crashes() -> list[str]:
            log = self.processes.log_of(self.proc)
            return [
                line
                for line in log.splitlines()
                if "handler_failed" in line or "decide_failed" in line
            ]

        # A crash already fails the check: no need to wait out the timeout for the answers it cost.
        wait_until(lambda: not missing() or crashes(), timeout=15.0)
        self.alive()
        failed, lost = crashes(), missing()
        assert not failed and not lost, (
            f"{self.service}: {len(lost)} of {len(wanted)} valid {path} messages unanswered "
            f"on {out_path}, "
            f"first: {lost[0][1] if lost else None!r:.1500}\nfailures:\n"
            + "\n".join(failed[:5])[:4000]
        )
        return {k for k, _ in wanted}


def _get(obj, path):
    for part in path:
        obj = obj[part]
    return obj


def sample(name: str, **changes) -> BaseModel:
    return samples()[name].model_copy(update=changes)


@pytest.fixture
def observer(router):
    obs = Observer(router)
    yield obs
    obs.close()


def start(processes, router, observer, command: str, service: str, output: str) -> ServiceUnderFuzz:
    proc = processes.giveway(command, "serve", "--connect", router, name=service)
    observer.watch(output)
    return ServiceUnderFuzz(observer, proc, processes, service)


class Feeds:
    """Valid inputs with increasing stamps; the tags (source_seq) of those that carry one."""

    def __init__(self, observer: Observer) -> None:
        self.obs = observer
        self.stamps = itertools.count(100)
        self.tags: set[int] = set()

    def _tag(self) -> int:
        tag = self.obs.seq()
        self.tags.add(tag)
        return tag

    def objects(self) -> v1.ObjectList:
        return sample("ObjectList", stamp=float(next(self.stamps)))

    def ego(self) -> v1.EgoState:
        return sample("EgoState", stamp=float(next(self.stamps)))

    def predictions(self) -> PredictedObjects:
        return sample("PredictedObjects", stamp=float(next(self.stamps)), source_seq=self._tag())

    def decision(self) -> YieldDecision:
        stamp = float(next(self.stamps))
        return sample("YieldDecision", stamp=stamp, source_stamp=stamp, source_seq=self._tag())

    def prediction_inputs(self) -> dict:
        return {
            "map/lanes": lambda: samples()["MapLanes"],
            "map/stop_lines": lambda: samples()["StopLines"],
            "perception/objects": self.objects,
        }

    def decider_inputs(self) -> dict:
        return {
            "ego/state": lambda: samples()["EgoState"],
            "ego/route": lambda: samples()["EgoRoute"],
            "map/lanes": lambda: samples()["MapLanes"],
            "map/stop_lines": lambda: samples()["StopLines"],
            "prediction/objects": self.predictions,
        }

    def fsm_inputs(self) -> dict:
        return {"ego/state": self.ego, "decision/yield": self.decision}


def test_prediction_rejects_every_bad_input_and_never_predicts_from_it(router, processes, observer):
    svc = start(processes, router, observer, "prediction", "prediction", "prediction/objects")
    feeds = Feeds(observer)
    svc.probe(feeds.prediction_inputs())
    svc.fuzz("map/lanes", samples()["MapLanes"])
    svc.fuzz("map/stop_lines", samples()["StopLines"])
    first = observer.seq()
    svc.fuzz("perception/objects", feeds.objects())
    invalid_seqs = set(range(first, observer.seq() + 1)) - {
        svc.last_valid_seq["perception/objects"]
    }

    answer = svc.send_valid("perception/objects", feeds.objects())
    assert wait_until(lambda: answer in observer.seqs_of("prediction/objects"), timeout=10.0), (
        "prediction stopped answering valid ObjectLists after the fuzz"
    )
    svc.alive()
    assert not observer.bad_outputs, observer.bad_outputs
    answered = set(observer.seqs_of("prediction/objects"))
    assert not answered & invalid_seqs, (
        f"predicted from invalid ObjectLists: {sorted(answered & invalid_seqs)}"
    )


def test_prediction_answers_every_valid_object_list_with_extreme_values(
    router, processes, observer
):
    svc = start(processes, router, observer, "prediction", "prediction", "prediction/objects")
    feeds = Feeds(observer)
    svc.probe(feeds.prediction_inputs())
    # A yaw that jumps from the largest finite float to its negative once gave NaN trajectories.
    car = samples()["ObjectList"].objects[0]
    spin = tuple(
        (v1.ObjectList(stamp=0.0, objects=[car.model_copy(update={"yaw": yaw})]), None)
        for yaw in (1.7e308, -1.7e308)
    )
    svc.extremes("perception/objects", OBJECT_LISTS, "prediction/objects", fixed=spin)


def test_decider_rejects_every_bad_input_and_never_decides_from_it(router, processes, observer):
    svc = start(processes, router, observer, "decider", "yield_decider", "decision/yield")
    feeds = Feeds(observer)
    inputs = feeds.decider_inputs()
    svc.probe(inputs)
    for path in ("ego/state", "ego/route", "map/lanes", "map/stop_lines"):
        svc.fuzz(path, inputs[path]())
    svc.fuzz("prediction/objects", feeds.predictions(), tag="source_seq")

    after = feeds.predictions()
    svc.send_valid("prediction/objects", after)
    assert wait_until(
        lambda: after.source_seq in observer.seqs_of("decision/yield"), timeout=10.0
    ), "the decider stopped deciding on valid predictions after the fuzz"
    svc.alive()
    assert not observer.bad_outputs, observer.bad_outputs
    derived = set(observer.seqs_of("decision/yield"))
    assert not derived & svc.invalid_tags, (
        f"decisions from invalid predictions: {sorted(derived & svc.invalid_tags)}"
    )
    # 0 is the watchdog's FailSafe before any valid prediction arrived.
    assert derived <= feeds.tags | {0}, (
        f"decisions from unknown predictions: {sorted(derived - feeds.tags - {0})}"
    )


def test_decider_decides_on_every_valid_prediction_with_extreme_values(router, processes, observer):
    svc = start(processes, router, observer, "decider", "yield_decider", "decision/yield")
    feeds = Feeds(observer)
    svc.probe(feeds.decider_inputs())
    # One agent crossing ego's route whose predicted path jumps 1e15 m in a second.
    crossing = versioned_samples()["PredictedObjects", 2]
    agent = crossing.objects[0]
    mode = agent.modes[0].model_copy(
        update={"trajectory": np.array([(0.0, 10.0, -10.0, 1.5708, 8.0), (1.0, 10.0, 1e15, 1.5708, 8.0)])}
    )
    far = v3.from_v2(crossing.model_copy(update={"objects": [agent.model_copy(update={"modes": [mode]})]}))
    svc.extremes(
        "prediction/objects",
        PREDICTIONS,
        "decision/yield",
        tag="source_seq",
        before=("ego/state", EGO_STATES),
        fixed=((far, samples()["EgoState"]),),
    )


def test_fsm_rejects_every_bad_input_and_never_steps_on_it(router, processes, observer):
    svc = start(processes, router, observer, "fsm", "fsm", "behavior/state")
    feeds = Feeds(observer)
    svc.probe(feeds.fsm_inputs())
    svc.fuzz("ego/state", feeds.ego())
    svc.fuzz("decision/yield", feeds.decision(), tag="source_seq")
    # Extremes here too: the FSM is cheap to start only once.
    feeds.tags |= svc.extremes(
        "decision/yield",
        DECISIONS,
        "behavior/state",
        tag="source_seq",
        before=("ego/state", EGO_STATES),
    )

    after = feeds.decision()
    svc.send_valid("decision/yield", after)
    assert wait_until(
        lambda: after.source_seq in observer.seqs_of("behavior/state"), timeout=10.0
    ), "the fsm stopped stepping on valid decisions after the fuzz"
    svc.alive()
    assert not observer.bad_outputs, observer.bad_outputs
    used = {s for s in observer.seqs_of("behavior/state") if s is not None}
    assert not used & svc.invalid_tags, (
        f"behaviour from invalid decisions: {sorted(used & svc.invalid_tags)}"
    )
    assert used <= feeds.tags, f"behaviour from unknown decisions: {sorted(used - feeds.tags)}"


class MapQueries:
    """Requests to the map service's queryables and what each answer must look like."""

    def __init__(self, observer: Observer, proc, processes) -> None:
        self.obs, self.proc, self.processes = observer, proc, processes

    def ask(self, path: str, payload: bytes | None) -> tuple[str, object]:
        replies = [
            r
            for r in self.obs.session.get(KEYS.query(path), payload=payload, timeout=10.0)
            # Zenoh itself adds a "Timeout" error when the final answer is late on a loaded
            # machine; it is not the service's answer.
            if not (r.err is not None and r.err.payload.to_bytes() == b"Timeout")
        ]
        log = self.processes.log_of(self.proc)[-2000:]
        assert len(replies) == 1, f"{path}: {len(replies)} replies to {payload!r:.200}\n{log}"
        reply = replies[0]
        if reply.ok is not None:
            return "ok", decode(reply.ok.payload.to_bytes(), QUERIES[path][1])
        return "err", reply.err.payload.to_bytes().decode()

    def fuzz(self, path: str, request: BaseModel) -> None:
        request_model = QUERIES[path][0]
        expected: list[str] = []

        def expect_err(payload: bytes | None, reason: str | None = None) -> None:
            kind, answer = self.ask(path, payload)
            assert kind == "err" and answer, f"{path}: {payload!r:.200} answered {answer}"
            if reason is not None:
                assert answer == reason
            expected.append(answer)

        @FUZZ
        @given(
            data=st.deferred(
                lambda: invalid_strategy(request_model, 64 << 20, envelope(request, 0))
            )
        )
        def hypothesis_requests(data: bytes) -> None:
            expect_err(data, reason_if_invalid(data, request_model, 64 << 20))

        hypothesis_requests()
        expect_err(None)
        # Valid by schema, wrong for this map: a clear error or an empty answer, never silence.
        if path == "map/route":
            for lanes in (("nope", "main_far"), ("side", "nope"), ("main_far", "side")):
                req = request.model_copy(update={"from_lane": lanes[0], "to_lane": lanes[1]})
                kind, answer = self.ask(path, encode(req, seq=0, source=SOURCE))
                assert kind == "err" and answer, f"route {lanes} answered {answer}"
                expected.append(answer)
        else:
            pose = request.pose.model_copy(update={"x": 1e9, "y": -1e9})
            kind, answer = self.ask(
                path, encode(request.model_copy(update={"pose": pose}), seq=0, source=SOURCE)
            )
            assert kind == "ok" and answer.lane is None, answer

        name = f"rejected/query/{path}"
        assert wait_until(lambda: self.obs.counter("map", name) >= len(expected), timeout=15.0)
        snap = self.obs.latest("map")
        assert snap.counters[name] == len(expected)
        reported = [r.reason for r in snap.rejections if r.stream == f"query/{path}"]
        assert Counter(reported) == Counter(r[:1000] for r in expected)
        assert self.ask(path, encode(request, seq=0, source=SOURCE))[0] == "ok"


def test_map_queryables_reject_every_bad_request_with_a_reason(router, processes, observer):
    tee = str(REPO / "tests/data/map/tee.yaml")
    proc = processes.giveway("map", "serve", tee, "--connect", router, name="map")
    svc = ServiceUnderFuzz(observer, proc, processes, "map")
    queries = MapQueries(observer, proc, processes)
    route = samples()["RouteRequest"].model_copy(
        update={"from_lane": "side", "to_lane": "main_far"}
    )
    valid = {"map/route": route, "map/nearest_lane": samples()["NearestLaneRequest"]}
    assert wait_until(lambda: observer.latest("map") is not None, timeout=20.0)
    for path, request in valid.items():
        assert queries.ask(path, encode(request, seq=0, source=SOURCE))[0] == "ok"
    for path, request in valid.items():
        queries.fuzz(path, request)
    svc.alive()
