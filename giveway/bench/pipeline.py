"""Drive the real service processes with a synthetic scene and time every answer.

The benchmark process stands where the SUMO bridge stands: it publishes the map
(latched), ego's route and, at a fixed rate, ego's state and the object list; it
receives the behaviour state that answers each object list (matched by the
``source_seq`` the chain carries) and records the time in between.
"""

import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import msgpack
import numpy as np
import zenoh

from giveway.bench.scene import SyntheticScene
from giveway.runtime import Node, RuntimeConfig
from giveway.schemas import encode
from giveway.schemas.v1 import BehaviorState
from giveway.sim.stack import Stack

# The stages between the hops, named after the service that answers on the next one.
STAGES = (("prediction", "perception/objects", "prediction/objects"),
          ("decider", "prediction/objects", "decision/yield"),
          ("fsm", "decision/yield", "behavior/state"))


def start_stack(logdir: str) -> Stack:
    """A router and the three per-cycle services with their own defaults; the benchmark
    publishes the map itself."""
    stack = Stack(Path(logdir), settings={})
    try:
        stack.start(None)
    except BaseException:
        stack.stop()
        raise
    return stack


def attach_recorder(stack: Stack, out: Path, *, foxglove: bool = True, timeout: float = 60.0) -> None:
    """A ``giveway record`` process on the stack's router, writing ``out``, started before the
    measured run and stopped with the stack (its CPU shows as ``recorder``); returns once it
    says it records (its probe came back through the bus)."""
    from giveway.launcher import processes

    log = Path(stack.logdir) / "recorder.log"
    argv = ["record", "--connect", stack.endpoint, "--out", str(out)] + ([] if foxglove else ["--no-foxglove"])
    stack.procs["recorder"] = proc = processes.spawn(processes.giveway_argv(*argv), log=log)
    deadline = time.monotonic() + timeout
    while "recording giveway/" not in (log.read_text() if log.is_file() else ""):
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"the recorder did not start: see {log}")
        time.sleep(0.1)


@dataclass
class RunResult:
    latencies_ms: list[float]
    sent: int
    sizes: dict[str, int]
    rss_samples: list[dict[str, float]] = field(default_factory=list)
    peak_rss: dict[str, float] = field(default_factory=dict)
    # [ms] per stage: first sight of the ObjectList's answer on the stage's input hop to
    # first sight on its output hop (the bench, ObjectList's publisher, stands for the first)
    stage_ms: dict[str, list[float]] = field(default_factory=dict)
    # per service, over the measured cycles: CPU ms and context switches per ObjectList
    cpu_ms_per_cycle: dict[str, float] = field(default_factory=dict)
    switches_per_cycle: dict[str, float] = field(default_factory=dict)

    @property
    def dropped(self) -> int:
        return self.sent - len(self.latencies_ms)

    def percentile(self, q: float) -> float:
        return float(np.percentile(self.latencies_ms, q)) if self.latencies_ms else float("nan")

    def stage_percentiles(self) -> dict[str, dict[str, float]]:
        return {s: {"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99))}
                for s, v in self.stage_ms.items() if v}


class ProcessWork:
    """[s] CPU time (user + system, all threads) and context switches (all threads) of a
    process so far, each ``sample()``. Per cycle, these stay comparable when the machine is
    loaded and its latencies are not: a change that saves work or thread hand-offs shows
    here. The kernel counts a process's switches per thread only, and forgets a thread's when
    it ends, so each thread's count is kept as last sampled: a thread that ended since keeps
    that count (its switches after the sample before are not seen), and the total never goes
    back. CPU time includes ended threads (the kernel keeps it per process)."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self._switches: dict[str, int] = {}  # per thread id, as last sampled

    def sample(self) -> tuple[float, int]:
        with open(f"/proc/{self.pid}/stat") as stat:
            fields = stat.read().rsplit(")", 1)[1].split()
        cpu = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        for task in os.listdir(f"/proc/{self.pid}/task"):
            try:
                with open(f"/proc/{self.pid}/task/{task}/status") as status:
                    self._switches[task] = sum(int(line.split()[1]) for line in status if "ctxt_switches" in line)
            except OSError:  # a thread that ended meanwhile
                continue
        return cpu, sum(self._switches.values())


def source_seq_of(data: bytes) -> int | None:
    """The ``source_seq`` of an envelope's payload, read past everything else without
    building it: the bench must not spend a stage's time decoding what it times."""
    unpacker = msgpack.Unpacker(raw=False)
    unpacker.feed(data)
    try:
        for _ in range(unpacker.read_map_header()):
            if unpacker.unpack() != "payload":
                unpacker.skip()
                continue
            for _ in range(unpacker.read_map_header()):
                if unpacker.unpack() == "source_seq":
                    value = unpacker.unpack()
                    return value if isinstance(value, int) else None
                unpacker.skip()
            return None
    except (msgpack.UnpackException, ValueError, TypeError):
        return None
    return None


class _Hops:
    """What the bench sees of each measured ObjectList: when it was sent, when its answer
    first showed on each hop, and the largest payload per hop."""

    def __init__(self) -> None:
        self.sent_at: dict[int, float] = {}  # ObjectList seq -> send time, measured objects only
        self.arrived_at: dict[int, float] = {}  # source_seq -> first BehaviorState answering it
        self.seen_at: dict[str, dict[int, float]] = {p: {} for p in ("prediction/objects", "decision/yield")}
        self.sizes: dict[str, int] = {}
        self.lock = threading.Lock()

    def on_state(self, state: BehaviorState, env) -> None:
        arrived = time.perf_counter()
        if state.source_seq is not None:
            with self.lock:
                self.arrived_at.setdefault(state.source_seq, arrived)

    def size_of(self, path):
        # Raw bytes only: decoding megabytes of predictions here would slow the very
        # process that times the answers.
        def record(sample) -> None:
            arrived = time.perf_counter()
            data = sample.payload.to_bytes()
            self.sizes[path] = max(self.sizes.get(path, 0), len(data))
            if path in self.seen_at:
                seq = source_seq_of(data)
                if seq is not None:
                    with self.lock:
                        self.seen_at[path].setdefault(seq, arrived)
        return record

    def latencies_and_stages(self) -> tuple[list[float], dict[str, list[float]]]:
        """[ms] per answered ObjectList, its round trip; per stage (STAGES), its spans."""
        sent_at = self.sent_at
        with self.lock:
            latencies = [(self.arrived_at[s] - t) * 1e3 for s, t in sent_at.items() if s in self.arrived_at]
            times = {"perception/objects": dict(sent_at), **{p: dict(v) for p, v in self.seen_at.items()},
                     "behavior/state": dict(self.arrived_at)}
        stages = {name: [(times[b][s] - times[a][s]) * 1e3 for s in sent_at if s in times[a] and s in times[b]]
                  for name, a, b in STAGES}
        return latencies, stages


def run_pipeline(stack: Stack, n_agents: int, *, rate: float, seconds: float, warmup: float = 3.0) -> RunResult:
    scene = SyntheticScene(n_agents)
    node = Node("bench", RuntimeConfig(connect=[stack.endpoint]))
    lanes, stop_lines = scene.map_messages()
    pubs = {p: node.publisher(p) for p in ("map/lanes", "map/stop_lines", "ego/route", "ego/state",
                                            "perception/objects")}
    hops = _Hops()
    node.subscribe("behavior/state", hops.on_state, ordered=False)
    # on Zenoh's receiving thread, as the services' Node subscribes and the floor listens
    raw_subs = [node.session.declare_subscriber(node.keys.stream(p),
                                                zenoh.handlers.Callback(hops.size_of(p), indirect=False))
                for p in ("prediction/objects", "decision/yield", "behavior/state")]
    try:
        pubs["map/lanes"].put(lanes)
        pubs["map/stop_lines"].put(stop_lines)
        pubs["ego/route"].put(scene.route(0.0))
        total = int((warmup + seconds) * rate)
        first_measured = int(warmup * rate)
        counters = _counters(stack)
        rss, work_at_start = _drive(stack, scene, pubs, hops, counters, rate=rate, total=total,
                                    first_measured=first_measured)
        time.sleep(1.0)
        work = {name: (cpu - work_at_start[name][0], switches - work_at_start[name][1])
                for name, (cpu, switches) in _work(counters).items() if name in work_at_start}
        cycles = max(total - first_measured, 1)
        for sub in raw_subs:
            sub.undeclare()
        latencies, stages = hops.latencies_and_stages()
        return RunResult(latencies, len(hops.sent_at), hops.sizes, rss, stack.rss_mb("VmHWM"), stages,
                         {name: cpu * 1e3 / cycles for name, (cpu, _) in work.items()},
                         {name: switches / cycles for name, (_, switches) in work.items()})
    finally:
        node.close()


def _drive(stack: Stack, scene: SyntheticScene, pubs: dict, hops: _Hops, counters: dict[str, ProcessWork], *,
           rate: float, total: int,
           first_measured: int) -> tuple[list[dict[str, float]], dict[str, tuple[float, int]]]:
    """Publish ego's state and the objects ``total`` times at ``rate``, timing those from
    ``first_measured`` on; returns the services' memory once a second and their work so far
    when the measured cycles began."""
    period = 1.0 / rate
    rss: list[dict[str, float]] = []
    next_at = time.perf_counter()
    work_at_start: dict[str, tuple[float, int]] = {}
    for k in range(total):
        stamp = k * period
        objects = scene.objects(stamp)
        if k == 0:
            hops.sizes["perception/objects"] = len(encode(objects, seq=0, source="bench"))
        pubs["ego/state"].put(scene.ego(stamp))
        started = time.perf_counter()
        seq = pubs["perception/objects"].put(objects)
        if k == first_measured:
            work_at_start = _work(counters)
        if k >= first_measured:
            hops.sent_at[seq] = started
        if k % max(int(rate), 1) == 0:
            rss.append(stack.rss_mb())
        next_at += period
        time.sleep(max(0.0, next_at - time.perf_counter()))
    return rss, work_at_start


def _counters(stack: Stack) -> dict[str, ProcessWork]:
    # the router too (it only brokers discovery: the services' peers link directly) and
    # this process, which publishes the scene and listens on every hop
    counters = {name: ProcessWork(proc.pid) for name, proc in stack.procs.items()}
    counters["bench"] = ProcessWork(os.getpid())
    return counters


def _work(counters: dict[str, ProcessWork]) -> dict[str, tuple[float, int]]:
    work = {}
    for name, counter in counters.items():
        try:
            work[name] = counter.sample()
        except OSError:  # it exited: the run reports the missing answers
            continue
    return work
