"""giveway.launcher.processes: a child's log, its readiness on a port, stopping a group."""

import signal
import sys
from pathlib import Path

import pytest

from giveway.launcher import processes


def test_a_child_writes_its_output_unbuffered_into_its_log_with_the_extra_environment(tmp_path: Path) -> None:
    log = tmp_path / "logs" / "child.log"
    code = "import os, sys; print(os.environ['EXTRA'], os.environ['PYTHONUNBUFFERED']); print('err', file=sys.stderr)"
    proc = processes.spawn([sys.executable, "-c", code], log=log, env={"EXTRA": "here"})
    assert proc.wait(timeout=30) == 0
    assert log.read_text().split() == ["here", "1", "err"]
    proc = processes.spawn([sys.executable, "-c", "print('again')"], log=log)
    assert proc.wait(timeout=30) == 0
    assert log.read_text().split()[-1] == "again"  # appended
    proc = processes.spawn([sys.executable, "-c", "print('fresh')"], log=log, append=False)
    assert proc.wait(timeout=30) == 0
    assert log.read_text().split() == ["fresh"]


def test_a_child_without_a_log_speaks_on_a_pipe() -> None:
    proc = processes.spawn([sys.executable, "-c", "print('ready', flush=True)"], log=None)
    assert proc.stdout.readline() == "ready\n"
    assert proc.wait(timeout=30) == 0
    proc.stdout.close()


def test_giveway_argv_runs_this_python() -> None:
    argv = processes.giveway_argv("router", "--listen", "x")
    assert argv == [sys.executable, "-m", "giveway.cli", "router", "--listen", "x"]


def test_waiting_for_a_port_fails_when_the_process_exits_first(tmp_path: Path) -> None:
    proc = processes.spawn([sys.executable, "-c", "raise SystemExit(3)"], log=tmp_path / "x.log")
    proc.wait(timeout=30)
    endpoint = f"tcp/127.0.0.1:{processes.free_port()}"
    with pytest.raises(RuntimeError, match="the router exited with 3 before listening on"):
        processes.wait_for_port(endpoint, proc, what="the router")
    with pytest.raises(TimeoutError, match="nothing listens"):
        processes.wait_for_port(endpoint, timeout=0.1)


def test_stop_terminates_the_group_and_kills_what_ignores_sigterm(tmp_path: Path) -> None:
    stubborn = (
        "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); print('ready', flush=True); time.sleep(60)"
    )
    a = processes.spawn([sys.executable, "-c", stubborn], log=None)
    b = processes.spawn([sys.executable, "-c", "import time; time.sleep(60)"], log=tmp_path / "b.log")
    assert a.stdout.readline() == "ready\n"  # its SIGTERM handler is in place
    done = processes.spawn([sys.executable, "-c", "pass"], log=tmp_path / "c.log")
    done.wait(timeout=30)
    assert processes.stop([a, b, done], grace=0.5) == [a, b]
    assert a.returncode == -signal.SIGKILL
    assert b.returncode == -signal.SIGTERM
    a.stdout.close()


def test_rss_of_a_process_that_is_gone_is_nan() -> None:
    import os

    assert processes.rss_mb(os.getpid()) > 0
    proc = processes.spawn([sys.executable, "-c", "pass"], log=None)
    proc.wait(timeout=30)
    proc.stdout.close()
    assert processes.rss_mb(proc.pid) != processes.rss_mb(proc.pid)  # nan
