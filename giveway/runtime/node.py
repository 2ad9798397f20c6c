"""The imperative shell every service shares: one Zenoh session, typed streams,
a liveliness token, periodic Diagnostics, timers and graceful shutdown.

Service logic runs under one lock per node (Zenoh calls back on its own threads),
so a service's handlers never race each other. A handler that raises does not
kill the node: the failure is counted and reported on Diagnostics.
"""

import gc
import itertools
import secrets
import threading
import time
import traceback
from collections.abc import Callable, Collection
from typing import Any, TypeVar

import zenoh
import zenoh.ext as zext
from pydantic import BaseModel

from giveway.runtime.config import RuntimeConfig, zenoh_config
from giveway.runtime.diagnostics import DiagnosticsBook
from giveway.runtime.log import Logger
from giveway.runtime.ordering import SeqOrder
from giveway.runtime.publisher import Publisher, counter_name, initial_seq
from giveway.runtime.shutdown import install as stop_on_signals
from giveway.runtime.tls import EXPLAIN_AFTER_S, explain, tls_files
from giveway.schemas import STREAMS, Envelope, KeySpace, SchemaError, decode_envelope, encode, stream_version
from giveway.schemas.registry import QUERIES, Stream
from giveway.schemas.v1 import Diagnostics

M = TypeVar("M", bound=BaseModel)
Handler = Callable[[Any, Envelope], None]

LIVELINESS_POLL_S = 1.0
# Allocations between two young garbage collections (CPython: 700). A 100-agent cycle
# allocates tens of thousands of objects that live until it ends; collecting every 700
# walks and promotes them again and again (10-15 % of a cycle's non-compute time).
GC_YOUNG_THRESHOLD = 20_000


def settle_gc() -> None:
    """Exempt everything alive now from the cyclic garbage collector's later passes. Each
    full pass otherwise walks all long-lived state again, a 20-40 ms pause inside some
    cycle's answer every few cycles (the e2e p99). What an earlier call exempted goes back
    to the collector first: the state it held then (a map, a route) may be garbage now, and
    in reference cycles, which only the collector frees (a frozen cycle never is). Collects,
    so no garbage is exempted. Also spaces young collections out (GC_YOUNG_THRESHOLD)."""
    gc.unfreeze()
    gc.collect()
    gc.freeze()
    gc.set_threshold(GC_YOUNG_THRESHOLD, *gc.get_threshold()[1:])


# A decoded sample with the perf_counter times it was received and decoded at.
Arrival = tuple[Envelope, float, float]


class _Mailbox:
    """One slot: a newer message replaces one not yet taken (``on_skip`` counts it)."""

    def __init__(self, on_skip: Callable[[], None]) -> None:
        self._cond = threading.Condition()
        self._item: Arrival | None = None
        self._on_skip = on_skip

    def put(self, item: Arrival) -> None:
        with self._cond:
            if self._item is not None:
                self._on_skip()
            self._item = item
            self._cond.notify()

    def take(self, timeout: float) -> Arrival | None:
        with self._cond:
            if self._item is None:
                self._cond.wait(timeout)
            item, self._item = self._item, None
            return item


class Node:
    def __init__(self, service: str, runtime: RuntimeConfig | None = None, *, log: Logger | None = None) -> None:
        self.service = service
        # this run of the producer: every envelope it sends carries it, and readers check
        # seq order within a session only (giveway.runtime.ordering)
        self.session_id = secrets.token_hex(8)
        self.runtime = runtime or RuntimeConfig()
        self.keys = KeySpace(self.runtime.vehicle)
        self.log = log or Logger(service)
        self.lock = threading.RLock()
        # notified after every handled sample, so a handler can wait for another stream's
        # input (wait_for) while the node lock is free for that stream's handler
        self._handled = threading.Condition(self.lock)
        self._worker_threads: set[int] = set()
        self._seq_lock = threading.Lock()
        self.diagnostics = DiagnosticsBook(service)
        self._stop = threading.Event()
        self._entities: list[Any] = []
        self._threads: list[threading.Thread] = []
        opened = threading.Event()
        self._explain_tls(opened)
        self.session = zenoh.open(zenoh_config(self.runtime))  # a client waits here for its router
        opened.set()
        self._token = self.session.liveliness().declare_token(self.keys.liveliness(service))
        self._diag_pub = self.session.declare_publisher(self.keys.diagnostics(service))
        self._diag_seq = itertools.count(initial_seq())
        self.every(self.runtime.diagnostics_period, self.publish_diagnostics)

    def _explain_tls(self, opened: threading.Event) -> None:
        """A client whose session has not opened within EXPLAIN_AFTER_S over TLS: log once
        per reason why a handshake with each endpoint fails (giveway.runtime.tls), as Zenoh
        only retries and the refusing router says nothing."""
        endpoints = [e for e in self.runtime.connect if e.startswith("tls/")]
        files = tls_files(self.runtime.zenoh_file) if endpoints else None
        if files is None:
            return

        def watch() -> None:
            said: set[str] = set()
            while not opened.wait(EXPLAIN_AFTER_S if not said else 30.0):
                for endpoint in endpoints:
                    why = explain(endpoint, files)
                    if why is not None and why not in said:
                        said.add(why)
                        self.log.error("tls_refused", endpoint=endpoint, why=why)

        threading.Thread(target=watch, name=f"{self.service}-tls", daemon=True).start()

    # -- streams ---------------------------------------------------------------
    def publisher(self, path: str, *, major: int | None = None) -> Publisher:
        """Publisher of ``path`` at ``major`` (default: the version the pipeline uses)."""
        stream = stream_version(path, major)
        pub = Publisher(self, stream, self.keys.stream(stream))
        self._entities.append(pub)
        return pub

    def subscribe(
        self,
        path: str,
        handler: Handler,
        *,
        ordered: bool = True,
        latest_only: bool = False,
        admit: Callable[[Any, Envelope], str | None] | None = None,
        major: int | None = None,
        sources: Collection[str] | None = None,
    ) -> None:
        """Decode every sample of ``path``; call ``handler(message, envelope)`` for valid ones.
        ``major`` picks a registered major version other than the pipeline's.
        ``sources``: the envelope sources taken, any other rejected (default: any, or with
        the runtime's ``check_sources`` the producer the stream registry names). A source is
        what the sender claims; only routers that check certificates make it an identity.

        Samples are decoded, and without ``latest_only`` handled, on Zenoh's receiving
        thread: a handler must not wait there for a query's replies.
        Invalid samples are rejected with the decoder's reason on Diagnostics. With
        ``ordered``, a sample whose seq is not above the last one of the same source
        and producer session is rejected as a duplicate or out of order
        (giveway.runtime.ordering: a count that went backwards for good is taken as
        the producer's new one). With ``latest_only``,
        samples are handled on a worker thread that always takes the
        newest one: when the handler is slower than the stream, the samples it
        could not reach in time are skipped and counted (``skipped/<path>``)
        instead of queueing up and making every later answer older. ``admit``
        checks each decoded sample in arrival order before that (e.g. stamp
        order) and returns a rejection reason or None.
        """
        stream = stream_version(path, major)
        if sources is None and self.runtime.check_sources:
            sources = (stream.producer,)
        self._subscribe_key(
            self.keys.stream(stream), stream, handler, ordered=ordered, latest_only=latest_only, admit=admit,
            sources=None if sources is None else frozenset(sources),
        )

    def subscribe_diagnostics(self, handler: Handler) -> None:
        self._subscribe_key(self.keys.all_diagnostics(), STREAMS["diagnostics"], handler, ordered=False)

    def _subscribe_key(
        self,
        key: str,
        stream: Stream,
        handler: Handler,
        *,
        ordered: bool,
        latest_only: bool = False,
        admit: Callable[[Any, Envelope], str | None] | None = None,
        sources: frozenset[str] | None = None,
    ) -> None:
        name = counter_name(stream)
        handle = self._handling(name, handler)
        if latest_only:
            mailbox = _Mailbox(lambda: self.diagnostics.count(f"skipped/{name}"))
            self._start_worker(f"{self.service}-{name}", mailbox, handle)
            deliver: Callable[[Arrival], None] = mailbox.put
        else:
            deliver = handle
        on_sample = self._admission(stream, name, deliver, ordered=ordered, admit=admit, sources=sources)
        self._entities.append(self._declare_subscriber(key, stream, on_sample))

    def _handling(self, name: str, handler: Handler) -> Callable[[Arrival], None]:
        """Calls ``handler`` on an admitted sample under the node lock; a failing handler is
        a rejection, not the node's end."""

        def handle(arrival: Arrival) -> None:
            env, received, decoded = arrival
            with self.lock:
                if self._stop.is_set():  # close() may have undeclared the publishers meanwhile
                    return
                timed = self.log.enabled("debug")
                started, cpu = time.perf_counter(), time.thread_time() if timed else 0.0
                try:
                    handler(env.message, env)
                except Exception as exc:  # a bug in one handler must not take the node down
                    self.reject(name, f"handler failed: {type(exc).__name__}: {exc}")
                    self.log.error("handler_failed", stream=name, trace=traceback.format_exc(limit=5))
                self._handled.notify_all()
                if timed:
                    # where a sample's time in this node goes: decoding and validating it,
                    # waiting for the worker and the node lock, the handler (publishing
                    # included); the handler's CPU time shows how much of it was waiting for a core
                    self.log.debug("handled", stream=name, seq=env.seq, decode_ms=(decoded - received) * 1e3,
                                   wait_ms=(started - decoded) * 1e3,
                                   handler_ms=(time.perf_counter() - started) * 1e3,
                                   handler_cpu_ms=(time.thread_time() - cpu) * 1e3)

        return handle

    def _admission(
        self,
        stream: Stream,
        name: str,
        deliver: Callable[[Arrival], None],
        *,
        ordered: bool,
        admit: Callable[[Any, Envelope], str | None] | None,
        sources: frozenset[str] | None = None,
    ) -> Callable[[zenoh.Sample], None]:
        """Decodes, counts and checks every sample (its source against ``sources``, seq order
        per source and session with ``ordered``, then ``admit``); passes on the admitted
        ones to ``deliver``."""
        order = SeqOrder()
        accepted = ", ".join(sorted(sources or ()))

        def on_sample(sample: zenoh.Sample) -> None:
            # Every sample is decoded and checked here, so each invalid one is
            # rejected with its reason even when a newer one supersedes it.
            received = time.perf_counter()
            if self._stop.is_set():
                return
            self.diagnostics.count(f"received/{name}")
            try:
                env = decode_envelope(sample.payload.to_bytes(), stream.model, max_bytes=stream.max_bytes)
            except SchemaError as exc:
                self.reject(name, str(exc))
                return
            if sources is not None and env.source not in sources:
                self.reject(name, f"source {env.source!r:.80} is not a producer of {name} (taken from: {accepted})")
                return
            with self._seq_lock:
                if ordered:
                    restarts = order.restarts
                    problem = order.check(env.source, env.session, env.seq)
                    if problem is not None:
                        self.reject(name, problem)
                        return
                    if order.restarts != restarts:
                        self.diagnostics.count(f"seq_restarts/{name}")
                        self.log.info("seq_restart", stream=name, source=env.source, session=env.session,
                                      seq=env.seq)
                problem = admit(env.message, env) if admit is not None else None
            if problem is not None:
                self.reject(name, problem)
                return
            deliver((env, received, time.perf_counter()))

        return on_sample

    def _declare_subscriber(self, key: str, stream: Stream, on_sample: Callable[[zenoh.Sample], None]) -> Any:
        if stream.latched:
            return zext.declare_advanced_subscriber(
                self.session,
                key,
                on_sample,
                history=zext.HistoryConfig(detect_late_publishers=True, max_samples=1),
                recovery=zext.RecoveryConfig(heartbeat=True),
            )
        # Run on Zenoh's receiving thread (zenoh-python's default hands every sample to
        # a Python thread of its own first: one more wake-up and context switch per
        # sample and hop, on a machine where each costs). Only decoding, the node's
        # handlers and non-blocking puts run there, never a query that waits for replies
        # the same thread would have to receive.
        return self.session.declare_subscriber(key, zenoh.handlers.Callback(on_sample, indirect=False))

    def _start_worker(self, name: str, mailbox: "_Mailbox", handle: Callable[[Arrival], None]) -> None:
        def loop() -> None:
            self._worker_threads.add(threading.get_ident())
            while not self._stop.is_set():
                arrival = mailbox.take(timeout=0.2)
                if arrival is not None:
                    handle(arrival)
                    # Freed now, while idle, not when the next sample is taken: tearing
                    # down a large message then delays the next answer.
                    arrival = None

        thread = threading.Thread(target=loop, name=name, daemon=True)
        thread.start()
        self._threads.append(thread)

    def wait_for(self, ready: Callable[[], bool], timeout: float) -> bool:
        """From a ``latest_only`` handler: wait up to ``timeout`` [s] until ``ready()`` holds,
        re-checked after every sample another handler took; True if it held. The node lock
        is free meanwhile. Not on Zenoh's receiving thread: the sample waited for may have to
        come in on that very thread."""
        if threading.get_ident() not in self._worker_threads:
            raise RuntimeError("Node.wait_for only works in a handler of a latest_only subscription")
        with self._handled:
            return self._handled.wait_for(ready, timeout)

    def reject(self, stream: str, reason: str) -> None:
        self.diagnostics.reject(stream, reason, time.time())
        self.log.warning("rejected", stream=stream, reason=reason)

    # -- queries ---------------------------------------------------------------
    def queryable(self, path: str, handler: Callable[[Any], BaseModel]) -> None:
        request_model, reply_model = QUERIES[path]
        key = self.keys.query(path)

        def on_query(query: zenoh.Query) -> None:
            self.diagnostics.count(f"queries/{path}")
            try:
                if query.payload is None:
                    raise SchemaError("<bytes>", "query carries no request payload")
                request = decode_envelope(query.payload.to_bytes(), request_model).message
                with self.lock:
                    reply = handler(request)
                if not isinstance(reply, reply_model):
                    raise TypeError(f"handler returned {type(reply).__name__}, not {reply_model.__name__}")
                query.reply(key, encode(reply, seq=0, source=self.service, stamp=time.time(), session=self.session_id))
            except (SchemaError, ValueError, KeyError, TypeError) as exc:
                self.reject(f"query/{path}", str(exc))
                query.reply_err(str(exc).encode())

        self._entities.append(self.session.declare_queryable(key, on_query))

    def query(self, path: str, request: BaseModel, timeout: float = 5.0) -> BaseModel:
        """Ask a queryable; returns the reply model or raises with the replier's error."""
        _, reply_model = QUERIES[path]
        payload = encode(request, seq=0, source=self.service, stamp=time.time())
        for reply in self.session.get(self.keys.query(path), payload=payload, timeout=timeout):
            if reply.ok is not None:
                return decode_envelope(reply.ok.payload.to_bytes(), reply_model).message
            raise RuntimeError(f"{path} query failed: {reply.err.payload.to_bytes().decode(errors='replace')}")
        raise TimeoutError(f"no answer to {path} within {timeout} s (is the service up?)")

    # -- timers, diagnostics, lifecycle ------------------------------------------
    def every(self, period: float, fn: Callable[[], None]) -> None:
        """Call ``fn`` under the node lock every ``period`` seconds until stopped."""

        def loop() -> None:
            next_at = time.monotonic()
            while not self._stop.is_set():
                next_at += period
                delay = next_at - time.monotonic()
                if delay < 0:  # fell behind: skip missed ticks instead of bursting
                    next_at = time.monotonic()
                    delay = 0.0
                if self._stop.wait(delay):
                    return
                self._call_timer(fn)

        thread = threading.Thread(target=loop, name=f"{self.service}-timer", daemon=True)
        thread.start()
        self._threads.append(thread)

    def after(self, delay: float, fn: Callable[[], None]) -> None:
        """Call ``fn`` once, under the node lock, ``delay`` seconds from now (not once stopped)."""

        def run() -> None:
            if not self._stop.is_set():
                self._call_timer(fn)

        timer = threading.Timer(delay, run)
        timer.daemon = True
        timer.start()

    def _call_timer(self, fn: Callable[[], None]) -> None:
        """A timer's call, under the node lock: a failure is counted and logged, never raised."""
        try:
            with self.lock:
                fn()
        except Exception as exc:
            self.diagnostics.count("timer_failures")
            self.log.error("timer_failed", error=repr(exc), trace=traceback.format_exc(limit=5))

    def publish_diagnostics(self) -> None:
        snapshot: Diagnostics = self.diagnostics.snapshot(time.time())
        self._diag_pub.put(
            encode(snapshot, seq=next(self._diag_seq), source=self.service, session=self.session_id)
        )

    def watch_liveliness(self, on_change: Callable[[str, bool], None]) -> None:
        """``on_change(service, alive)`` for every service of this vehicle, current ones included."""
        prefix = self.keys.liveliness("x")[:-1]
        alive: set[str] = set()
        guard = threading.Lock()

        def report(name: str, up: bool) -> None:
            with guard:
                if up == (name in alive):
                    return
                (alive.add if up else alive.discard)(name)
            on_change(name, up)

        def on_sample(sample: zenoh.Sample) -> None:
            report(str(sample.key_expr)[len(prefix):], sample.kind == zenoh.SampleKind.PUT)

        def poll() -> None:
            # The subscriber's history can miss a token declared while it starts (seen on
            # loaded machines): asking for the current tokens now and then closes that gap.
            for reply in self.session.liveliness().get(self.keys.all_liveliness(), timeout=0.5):
                if reply.ok is not None:
                    report(str(reply.ok.key_expr)[len(prefix):], True)

        sub = self.session.liveliness().declare_subscriber(self.keys.all_liveliness(), on_sample, history=True)
        self._entities.append(sub)
        self.every(LIVELINESS_POLL_S, poll)

    def settle(self) -> None:
        """``settle_gc``: call once long-lived state (modules, a map, a route) is in place."""
        settle_gc()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def stop(self) -> None:
        self._stop.set()

    def run(self) -> None:
        """Block until SIGINT/SIGTERM (or ``stop()``), then close cleanly."""
        if threading.current_thread() is threading.main_thread():
            stop_on_signals(self._stop, on_force=lambda code: self.log.warning("close_timed_out", exit=code))
        self.log.info("running", vehicle=self.runtime.vehicle, zid=str(self.session.info.zid()))
        with self.lock:
            self.settle()
        try:
            while not self._stop.wait(0.2):
                pass
        finally:
            self.close()

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2.0)
        with self.lock:
            try:
                self.publish_diagnostics()
            except Exception:  # best effort: the session may already be gone
                pass
            for entity in reversed(self._entities):
                try:
                    entity.undeclare()
                except Exception:
                    pass
            self._entities.clear()
            try:
                self._token.undeclare()
                self.session.close()
            except Exception:
                pass
        self.log.info("stopped")

    def __enter__(self) -> "Node":
        return self

    def __exit__(self, *_: object) -> None:
        self.close()
