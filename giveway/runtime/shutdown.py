"""Stopping a long-running process on SIGINT/SIGTERM within a bounded time.

The first signal asks the process to close cleanly (``stop`` is set) and arms a deadline:
a process still closing ``limit`` seconds later (a Zenoh session whose close waits on a
peer that is itself gone, on a loaded machine) exits at once instead of living on as an
orphan that holds its parent's pipes. A second signal (Ctrl-C in a terminal reaches a
service, then its launcher's SIGTERM) changes nothing: the close goes on under the same
deadline. A forced exit's code is the shell's for the first signal (128 + its number).
"""

import os
import signal
import threading
from collections.abc import Callable

CLOSE_LIMIT = 3.0  # [s] from the first stop signal to a forced exit; below the launchers' 5 s grace
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def stop_handler(
    stop: threading.Event,
    *,
    limit: float = CLOSE_LIMIT,
    on_force: Callable[[int], None] | None = None,
    exit_now: Callable[[int], None] = os._exit,
) -> Callable[[int, object], None]:
    """The signal handler: sets ``stop`` on the first signal and exits ``limit`` [s] later if
    the process has not ended by then; later signals change nothing. ``on_force(code)`` is
    told before a forced exit (a log line); ``exit_now`` is the exit (tests pass a fake)."""
    if limit <= 0:
        raise ValueError(f"limit is a time in seconds above 0, not {limit}")
    armed: list[int] = []

    def force(code: int) -> None:
        if on_force is not None:
            on_force(code)
        exit_now(code)

    def handler(signum: int, _frame: object) -> None:
        if armed:
            return
        armed.append(signum)
        stop.set()
        timer = threading.Timer(limit, force, args=(128 + signum,))
        timer.daemon = True
        timer.start()

    return handler


def install(
    stop: threading.Event, *, limit: float = CLOSE_LIMIT, on_force: Callable[[int], None] | None = None
) -> None:
    """``stop_handler`` for SIGINT and SIGTERM; only the main thread can install handlers."""
    handler = stop_handler(stop, limit=limit, on_force=on_force)
    for sig in STOP_SIGNALS:
        signal.signal(sig, handler)
