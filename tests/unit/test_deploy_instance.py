"""A launch's tag, its marked processes, children that die with their parent, and the
watchdog that cleans up after a launcher killed with SIGKILL (no root needed)."""

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

from conftest import wait_until

from giveway.launcher import instance, processes

SLEEPER = [sys.executable, "-c", "import time; time.sleep(120)"]


def _gone(pid: int) -> bool:
    return instance.start_time(pid) is None


def test_a_launch_is_named_by_its_placement_and_name(tmp_path: Path) -> None:
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    assert instance.tag_of(a) == instance.tag_of(str(a))
    assert len({instance.tag_of(a), instance.tag_of(b), instance.tag_of(a, "second")}) == 3
    assert instance.tag_of(a).startswith("gw") and len(instance.tag_of(a)) == 8


def test_a_child_started_with_die_with_parent_ends_when_its_parent_is_killed(tmp_path: Path) -> None:
    parent_code = textwrap.dedent(f"""
        import sys, time
        from pathlib import Path
        from giveway.launcher import processes
        child = processes.spawn({SLEEPER!r}, log=Path({str(tmp_path / "child.log")!r}), die_with_parent=True)
        print(child.pid, flush=True)
        time.sleep(120)
    """)
    parent = subprocess.Popen([sys.executable, "-c", parent_code], stdout=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    assert not _gone(child)
    parent.kill()
    parent.wait()
    assert wait_until(lambda: _gone(child), timeout=10), "the child outlived its parent"


def test_marked_processes_are_found_and_terminated(tmp_path: Path) -> None:
    tag = instance.tag_of(tmp_path / "p.yaml")
    mine = processes.spawn(SLEEPER, log=tmp_path / "m.log", env={instance.MARK: tag})
    other = processes.spawn(SLEEPER, log=tmp_path / "o.log", env={instance.MARK: tag + "x"})
    try:
        assert wait_until(lambda: [p.pid for p in instance.marked(tag)] == [mine.pid], timeout=10)
        instance.terminate(instance.marked(tag), grace=2.0)
        assert mine.wait(timeout=10) == -signal.SIGTERM
        assert other.poll() is None
    finally:
        processes.stop([mine, other], grace=1.0)


def test_the_watchdog_cleans_up_after_a_launcher_killed_with_sigkill(tmp_path: Path) -> None:
    tag = instance.tag_of(tmp_path / "p.yaml")
    # a launcher: its watchdog, a record, one marked child that would not die on its own
    launcher_code = textwrap.dedent(f"""
        import os, time
        from pathlib import Path
        from giveway.launcher import instance, processes
        tag = {tag!r}
        dog, pipe = instance.start_watchdog(tag, Path({str(tmp_path / "watchdog.log")!r}))
        me, d = instance.Proc.of(os.getpid()), instance.Proc.of(dog.pid)
        instance.write_record(tag, {{"launcher": {{"pid": me.pid, "start": me.start}},
                                     "watchdog": {{"pid": d.pid, "start": d.start}}}})
        child = processes.spawn({SLEEPER!r}, log=Path({str(tmp_path / "child.log")!r}),
                                env={{instance.MARK: tag}})
        print(dog.pid, child.pid, flush=True)
        time.sleep(120)
    """)
    launcher = subprocess.Popen([sys.executable, "-c", launcher_code], stdout=subprocess.PIPE, text=True)
    dog, child = map(int, launcher.stdout.readline().split())
    try:
        assert instance.running_launcher(tag) is not None
        launcher.kill()
        launcher.wait()
        assert wait_until(lambda: _gone(child) and _gone(dog), timeout=15), (
            (tmp_path / "watchdog.log").read_text()
        )
        assert instance.read_record(tag) is None
        assert "launcher_gone" in (tmp_path / "watchdog.log").read_text()
    finally:
        for pid in (child, dog):
            if not _gone(pid):
                os.kill(pid, signal.SIGKILL)


def test_a_launcher_that_says_exit_leaves_its_children_to_itself(tmp_path: Path) -> None:
    tag = instance.tag_of(tmp_path / "p.yaml")
    marked = processes.spawn(SLEEPER, log=tmp_path / "m.log", env={instance.MARK: tag})
    dog, pipe = instance.start_watchdog(tag, tmp_path / "watchdog.log")
    try:
        os.write(pipe, b"exit\n")
        os.close(pipe)
        assert dog.wait(timeout=15) == 0
        assert marked.poll() is None
    finally:
        processes.stop([marked], grace=1.0)
