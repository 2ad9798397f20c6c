"""``Recorder``: every stream of a vehicle from the bus into an MCAP file.

Zenoh's callbacks only queue (key, bytes, receipt time); one writer thread checks each
message against its key's schema and writes it (``McapSink``). The queue is bounded in
bytes (``max_queue_bytes``): a message that finds it full is dropped and counted per key,
never lost without a trace; the counts are printed at the end and stored in the file's
``giveway.recording`` metadata. A message that is no valid envelope of its stream is kept on
its key's rejected channel and counted; nothing in a message can stop the recorder.
"""

import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from giveway.record.channels import stream_of_key
from giveway.record.visual import Visualizer
from giveway.record.writer import McapSink
from giveway.runtime.config import RuntimeConfig, zenoh_config
from giveway.schemas import KeySpace, SchemaError, decode_envelope
from giveway.schemas.registry import MAJORS

PROBE = "_record_probe"  # a path no stream uses: the recorder's own reachability check
DEFAULT_QUEUE_BYTES = 512 << 20


@dataclass
class Summary:
    path: Path
    written: dict[str, int]
    rejected: dict[str, int]
    dropped: dict[str, int]
    reasons: list[str] = field(default_factory=list)
    seconds: float = 0.0
    visual: dict[str, int] = field(default_factory=dict)

    @property
    def total(self) -> int:
        return sum(self.written.values())

    def lines(self) -> list[str]:
        """What a person reads at the end of a recording: counts per key, drops and rejections."""
        out = [
            f"recorded {self.total} messages on {len(self.written)} channels in {self.seconds:.1f} s "
            f"to {self.path} (dropped {sum(self.dropped.values())}, rejected {sum(self.rejected.values())})"
        ]
        out += [f"  {key}: {n}" for key, n in sorted(self.written.items())]
        if self.visual:
            out.append(f"  and {sum(self.visual.values())} messages on {len(self.visual)} Foxglove channels")
        out += [f"  DROPPED {key}: {n} (queue full)" for key, n in sorted(self.dropped.items())]
        out += [f"  ! {reason}" for reason in self.reasons]
        return out


class Recorder:
    """Records from construction to ``close()``; ``wait_ready()`` returns once samples put
    through the bus reach it (so a run started after it is recorded from its first message)."""

    def __init__(
        self,
        out: Path,
        runtime: RuntimeConfig,
        *,
        max_queue_bytes: int = DEFAULT_QUEUE_BYTES,
        session: zenoh.Session | None = None,
        foxglove: bool = True,
    ) -> None:
        self.keys = KeySpace(runtime.vehicle)
        self._runtime = runtime
        self._sink = McapSink(Path(out))
        self._visualizer = Visualizer() if foxglove else None
        self._viz_prefix = f"/giveway/{self.keys.vehicle}/viz/"
        self._max_bytes = max_queue_bytes
        self._queue: deque[tuple[str, bytes, int]] = deque()
        self._queued_bytes = 0
        self._cond = threading.Condition()
        self._closing = False
        self.closed = False
        self._dropped: dict[str, int] = {}
        self._probed: set[str] = set()
        self._failure: str | None = None  # the last error writing the file, if any
        self._received = 0  # samples of the vehicle's streams that came in (dropped ones too)
        self._started = time.monotonic()
        self._own_session = session is None
        self.session = session if session is not None else zenoh.open(zenoh_config(runtime))
        self._subs = [self.session.declare_subscriber(self.keys.all_streams(m), self._on_sample) for m in MAJORS]
        self._thread = threading.Thread(target=self._drain, name="recorder", daemon=True)
        self._thread.start()

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if f"/{PROBE}/" in key:
            with self._cond:
                self._probed.add(key)
                self._cond.notify_all()
            return
        data = sample.payload.to_bytes()
        with self._cond:
            self._received += 1
            if self._queued_bytes + len(data) > self._max_bytes:
                self._dropped[key] = self._dropped.get(key, 0) + 1
                self._cond.notify_all()  # a count that wait_received waits on
                return
            self._queue.append((key, data, time.time_ns()))
            self._queued_bytes += len(data)
            self._cond.notify_all()

    def wait_ready(self, timeout: float = 30.0) -> bool:
        """Put probe samples from a second session until each of the recorder's subscriptions
        got one (the bus routes to it), up to ``timeout`` [s]."""
        probe = zenoh.open(zenoh_config(self._runtime))
        try:
            keys = [f"giveway/{self.keys.vehicle}/{PROBE}/@v{m}" for m in MAJORS]
            deadline = time.monotonic() + timeout
            with self._cond:
                while not set(keys) <= self._probed:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        return False
                    for k in keys:
                        probe.put(k, b"")
                    self._cond.wait(min(left, 0.1))
            return True
        finally:
            probe.close()

    def _drain(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._queue or self._closing)
                if not self._queue:
                    return
                key, data, log_time = self._queue.popleft()
                self._queued_bytes -= len(data)
            try:
                self._write(key, data, log_time)
            except Exception as exc:  # the file itself failed (disk full ...): count, go on
                with self._cond:
                    self._dropped[key] = self._dropped.get(key, 0) + 1
                    self._failure = f"{type(exc).__name__}: {exc}"

    def _write(self, key: str, data: bytes, log_time: int) -> None:
        stream = stream_of_key(key)
        try:
            if stream is None:
                raise SchemaError("<key>", "no registered stream has this key")
            env = decode_envelope(data, stream.model, max_bytes=stream.max_bytes)
        except SchemaError as exc:
            self._sink.reject(key, data, log_time=log_time, reason=str(exc))
            return
        except Exception as exc:  # a bug in a validator must not end the recording either
            self._sink.reject(key, data, log_time=log_time, reason=f"{type(exc).__name__}: {exc}")
            return
        self._sink.write(key, data, log_time=log_time, stamp=env.stamp, seq=env.seq)
        if self._visualizer is not None:
            try:
                visuals = self._visualizer.visuals(stream.path, env.message, log_time)
            except Exception as exc:  # a picture that cannot be drawn is no reason to lose data
                self._sink.counts.reasons.append(f"{key}: no visual ({type(exc).__name__}: {exc})")
                return
            for v in visuals:
                self._sink.write_visual(self._viz_prefix + v.topic, v.schema, v.data, log_time=log_time)

    def wait_received(self, count: int, timeout: float) -> bool:
        """Wait up to ``timeout`` [s] until ``count`` samples came in (written, rejected or dropped)."""
        with self._cond:
            return self._cond.wait_for(lambda: self._received >= count, timeout)

    def dropped(self) -> int:
        with self._cond:
            return sum(self._dropped.values())

    def close(self) -> Summary:
        """Stop listening, write what is queued, finish the file; what went in."""
        self.closed = True
        for sub in self._subs:
            sub.undeclare()
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        self._thread.join()
        if self._own_session:
            self.session.close()
        counts = self._sink.counts
        summary = Summary(
            path=self._sink.path,
            written=dict(counts.written),
            rejected=dict(counts.rejected),
            dropped=dict(self._dropped),
            reasons=list(counts.reasons) + ([f"writing failed: {self._failure}"] if self._failure else []),
            seconds=time.monotonic() - self._started,
            visual=dict(counts.visual),
        )
        self._sink.close(
            {
                "vehicle": self.keys.vehicle,
                "written": str(summary.total),
                "dropped": str(sum(summary.dropped.values())),
                "rejected": str(sum(summary.rejected.values())),
                **{f"dropped:{k}": str(n) for k, n in summary.dropped.items()},
            }
        )
        return summary
