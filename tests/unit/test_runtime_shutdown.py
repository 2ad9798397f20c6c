"""Stopping on SIGINT/SIGTERM in bounded time: the first signal asks, a deadline forces
the exit (a fake exit here; the jobs integration test has the real one)."""

import signal
import threading

import pytest

from giveway.runtime.shutdown import stop_handler


def _handler(limit: float = 60.0):
    stop, exits, told = threading.Event(), [], []
    exited = threading.Event()

    def exit_now(code: int) -> None:
        exits.append(code)
        exited.set()

    handler = stop_handler(stop, limit=limit, on_force=told.append, exit_now=exit_now)
    return handler, stop, exits, told, exited


def test_the_first_signal_asks_the_process_to_stop_and_does_not_exit() -> None:
    handler, stop, exits, told, _ = _handler()
    handler(signal.SIGTERM, None)
    assert stop.is_set() and exits == [] and told == []


def test_a_second_signal_neither_exits_nor_arms_another_deadline() -> None:
    handler, _, exits, told, exited = _handler(limit=0.2)
    handler(signal.SIGTERM, None)
    handler(signal.SIGINT, None)
    assert exits == []
    assert exited.wait(10.0)
    assert exits == [128 + signal.SIGTERM] and told == exits, "one forced exit, the first signal's code"


def test_a_process_still_closing_after_the_limit_is_made_to_exit() -> None:
    handler, stop, exits, told, exited = _handler(limit=0.05)
    handler(signal.SIGINT, None)
    assert stop.is_set()
    assert exited.wait(10.0), "the deadline did not force the exit"
    assert exits == [128 + signal.SIGINT] and told == exits


def test_the_limit_is_a_positive_time() -> None:
    with pytest.raises(ValueError, match="above 0"):
        stop_handler(threading.Event(), limit=0)
