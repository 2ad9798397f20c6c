"""The transport floor: the pipeline's hops and payload sizes through plain Zenoh relays.

Source → relay → relay → relay → sink, the same number of processes and hops as
bridge → prediction → decider → fsm → bridge, each relay publishing the size the
real stage publishes, doing no work. What this costs is what transport alone
costs on this machine, measured in the same run as the pipeline. The bench listens on
the intermediate hops too, as it does on the pipeline's (payload sizes, stage spans), so
both chains carry the same fan-out.
"""

import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import zenoh

from giveway.bench.pipeline import ProcessWork
from giveway.launcher import processes
from giveway.runtime.config import RuntimeConfig, zenoh_config
from giveway.schemas import KeySpace

HOPS = ("perception/objects", "prediction/objects", "decision/yield", "behavior/state")
# The relay between HOPS[i] and HOPS[i + 1] stands for the service that answers on HOPS[i + 1].
STAGE_NAMES = ("prediction", "decider", "fsm")


@dataclass(frozen=True)
class FloorResult:
    latencies_ms: list[float]
    sent: int
    # [ms] per relay, as the pipeline's stages (giveway.bench.pipeline.STAGES): its input hop to its output hop
    stage_ms: dict[str, list[float]] = field(default_factory=dict)
    # per relay (named as the stage it stands for), over the timed probes: CPU ms and context
    # switches per message, what the transport alone costs a process on this machine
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


class _Probes:
    """Send and arrival times of the probes, per hop; Zenoh's receiving threads record them."""

    def __init__(self) -> None:
        self.sent_at: dict[int, float] = {}
        self.latencies: list[float] = []
        self.lock = threading.Lock()
        # probe -> arrival on each hop, the first one its send time
        self.seen_at: list[dict[int, float]] = [{} for _ in HOPS]

    def on_hop(self, i: int):
        def record(sample: zenoh.Sample) -> None:
            arrived = time.perf_counter()
            probe = int.from_bytes(sample.payload.to_bytes()[:8], "little", signed=True)
            if probe >= 0:
                with self.lock:
                    self.seen_at[i].setdefault(probe, arrived)
        return record

    def on_back(self, sample: zenoh.Sample) -> None:
        arrived = time.perf_counter()
        probe = int.from_bytes(sample.payload.to_bytes()[:8], "little", signed=True)
        with self.lock:
            start = self.sent_at.pop(probe, None)
            if start is not None and probe >= 0:
                self.latencies.append((arrived - start) * 1e3)
                self.seen_at[0][probe] = start
                self.seen_at[-1][probe] = arrived

    def result(self, count: int, work: dict[str, tuple[float, int]] | None = None) -> FloorResult:
        seen_at = self.seen_at
        with self.lock:
            stages = {
                name: [(seen_at[i + 1][p] - seen_at[i][p]) * 1e3 for p in seen_at[-1]
                       if p in seen_at[i] and p in seen_at[i + 1]]
                for i, name in enumerate(STAGE_NAMES)
            }
        work = work or {}
        return FloorResult(
            latencies_ms=list(self.latencies), sent=count, stage_ms=stages,
            cpu_ms_per_cycle={name: cpu * 1e3 / max(count, 1) for name, (cpu, _) in work.items()},
            switches_per_cycle={name: switches / max(count, 1) for name, (_, switches) in work.items()},
        )


def measure_floor(router: str, sizes: list[int], *, rate: float, seconds: float, vehicle: str = "floor") -> FloorResult:
    """``sizes``: bytes published on each hop, in HOPS order."""
    if len(sizes) != len(HOPS):
        raise ValueError(f"need {len(HOPS)} payload sizes, one per hop")
    keys = KeySpace(vehicle)
    hop_keys = [keys.stream(h) for h in HOPS]
    relays = [
        processes.spawn(
            [sys.executable, "-m", "giveway.bench.relay", "--connect", router,
             "--sub", hop_keys[i], "--pub", hop_keys[i + 1], "--size", str(sizes[i + 1])],
            log=None,
        )
        for i in range(len(HOPS) - 1)
    ]
    session = zenoh.open(zenoh_config(RuntimeConfig(connect=[router])))
    probes = _Probes()
    # on Zenoh's receiving thread, as the bench listens on the pipeline's hops
    session.declare_subscriber(hop_keys[-1], zenoh.handlers.Callback(probes.on_back, indirect=False))
    for i in range(1, len(HOPS) - 1):
        session.declare_subscriber(hop_keys[i], zenoh.handlers.Callback(probes.on_hop(i), indirect=False))
    publisher = session.declare_publisher(hop_keys[0], congestion_control=zenoh.CongestionControl.BLOCK)
    filler = bytes(max(sizes[0] - 8, 0))
    try:
        for relay in relays:
            relay.stdout.readline()  # "relay ready"
        _warm_up(publisher, filler, probes.sent_at, probes.lock)
        period = 1.0 / rate
        count = int(seconds * rate)
        counters = [ProcessWork(r.pid) for r in relays]
        at_start = [c.sample() for c in counters]
        next_at = time.perf_counter()
        for probe in range(count):
            with probes.lock:
                probes.sent_at[probe] = time.perf_counter()
            publisher.put(probe.to_bytes(8, "little", signed=True) + filler)
            next_at += period
            time.sleep(max(0.0, next_at - time.perf_counter()))
        time.sleep(0.5)
        work = {
            name: (cpu - cpu0, switches - switches0)
            for name, c, (cpu0, switches0) in zip(STAGE_NAMES, counters, at_start, strict=True)
            for cpu, switches in [c.sample()]
        }
        return probes.result(count, work)
    finally:
        session.close()
        processes.stop(relays)


def _warm_up(publisher, filler: bytes, sent_at: dict[int, float], lock: threading.Lock) -> None:
    # Negative probe ids go through the chain until one returns: then every hop is matched.
    deadline = time.monotonic() + 15
    probe = -1
    while time.monotonic() < deadline:
        with lock:
            sent_at[probe] = time.perf_counter()
        publisher.put(probe.to_bytes(8, "little", signed=True) + filler)
        time.sleep(0.05)
        with lock:
            if probe not in sent_at:
                sent_at.clear()
                return
        probe -= 1
    raise TimeoutError("the relay chain did not come up within 15 s")
