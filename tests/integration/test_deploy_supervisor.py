"""The launcher's supervisor over real processes: restart with backoff, one-shots, clean stop."""

import os
import signal
import sys
import time
from pathlib import Path

from conftest import wait_until

from giveway.launcher.supervisor import Backoff, Supervisor

SLEEPER = [sys.executable, "-c", "import time; time.sleep(60)"]


def test_a_killed_process_is_restarted_at_once(tmp_path: Path) -> None:
    events = []
    sup = Supervisor(Backoff(first=0.1), on_event=lambda n, e, f: events.append((n, e)))
    try:
        child = sup.start("svc", SLEEPER, log=tmp_path / "svc.log")
        first = child.pid
        os.kill(first, signal.SIGKILL)
        assert wait_until(lambda: child.running and child.pid != first, timeout=5)
        assert child.restarts == 1
        assert ("svc", "crashed") in events
    finally:
        sup.stop()
    assert not child.running


def test_a_crash_loop_backs_off(tmp_path: Path) -> None:
    sup = Supervisor(Backoff(first=0.1, maximum=0.4, stable_after=10.0))
    try:
        child = sup.start(
            "bad", [sys.executable, "-c", "raise SystemExit(3)"], log=tmp_path / "bad.log"
        )
        assert wait_until(lambda: child.delay == 0.4, timeout=10)
        assert child.returncode == 3
        count = child.restarts
        time.sleep(0.3)  # shorter than the capped delay: at most one more start
        assert child.restarts - count <= 1
    finally:
        sup.stop()


def test_a_oneshot_is_not_restarted_and_reports_its_code(tmp_path: Path) -> None:
    sup = Supervisor()
    try:
        sup.start(
            "episode",
            [sys.executable, "-c", "raise SystemExit(7)"],
            log=tmp_path / "e.log",
            oneshot=True,
        )
        assert sup.wait("episode", timeout=10) == 7
        assert sup.children["episode"].restarts == 0
    finally:
        sup.stop()


def test_stop_terminates_in_groups_and_kills_what_ignores_sigterm(tmp_path: Path) -> None:
    stubborn = [
        sys.executable,
        "-c",
        "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); "
        "print('ready', flush=True); "
        "time.sleep(60)",
    ]
    order = []
    sup = Supervisor(on_event=lambda n, e, f: order.append(n) if e == "stopped" else None)
    a = sup.start("service", stubborn, log=tmp_path / "s.log")
    b = sup.start("router", SLEEPER, log=tmp_path / "r.log")
    assert wait_until(lambda: "ready" in (tmp_path / "s.log").read_text(), timeout=10)
    started = time.monotonic()
    sup.stop([["service"], ["router"]], grace=0.5)
    assert order == ["service", "router"]
    assert a.proc.returncode == -signal.SIGKILL
    assert b.proc.returncode == -signal.SIGTERM
    assert time.monotonic() - started < 5
