"""`giveway eval --jobs N` with the real pipeline: the serial run's JSON, and no process left
behind after Ctrl-C or a failure (every process it starts carries a mark to find it by)."""

import atexit
import functools
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import uuid
from pathlib import Path

import pytest
from conftest import REPO, wait_until

from giveway.launcher import instance
from giveway.launcher.processes import child_env

pytestmark = pytest.mark.slow
EPISODES = ["--suite", "left_turn", "--episodes", "3", "--seed", "1"]
# short episodes of three generated families, each with a network of its own
SCENARIOS = ["roundabout:1", "on_ramp:3", "t_junction:11"]
GENERATED = ["--suite", ",".join(SCENARIOS), "--episodes", "1", "--seed", "1"]


def _eval(tmp_path: Path, name: str, *args: str, tag: str = "") -> subprocess.Popen:
    env = child_env({instance.MARK: tag} if tag else {})
    return subprocess.Popen(
        [sys.executable, "-m", "giveway.cli", "eval", *args, "--workdir", str(tmp_path / f"w-{name}")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO, env=env,
        start_new_session=True,  # its own process group, as a shell gives a command
        preexec_fn=_ctrl_c_as_in_a_terminal,
    )


def _ctrl_c_as_in_a_terminal() -> None:
    """SIGINT as a terminal's foreground command has it: where the tests run in a background
    job (CI), SIGINT is ignored and a child inherits that, so Ctrl-C would reach nothing."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _finish(proc: subprocess.Popen, timeout: float = 300) -> tuple[int, str]:
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        raise AssertionError(f"eval did not end in {timeout} s; its stderr:\n{err[-4000:]}") from None
    return proc.returncode, err


@functools.cache
def serial_run() -> tuple[bytes, list[dict]]:
    """The serial run of GENERATED (giveway and never-yield), its JSON and decisions: run once,
    the reference of every test here and in test_sim_eval_ray that runs the same episodes
    side by side."""
    folder = Path(tempfile.mkdtemp(prefix="giveway-serial-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return run_generated(folder, "serial")


def run_generated(folder: Path, name: str, *extra: str) -> tuple[bytes, list[dict]]:
    """GENERATED with both policies and ``extra`` flags: the JSON's bytes and the decisions."""
    out, lines = folder / f"{name}.json", folder / f"{name}.jsonl"
    rc, err = _finish(_eval(
        folder, name, *GENERATED, "--policy", "giveway,never-yield", *extra,
        "--json", str(out), "--decisions", str(lines),
    ))
    assert rc == 0, err[-3000:]
    return out.read_bytes(), [json.loads(line) for line in lines.read_text().splitlines()]


def assert_serial_order(decisions: list[dict]) -> None:
    """The decisions of every episode come in the serial run's order of scenarios, none of an
    episode after the next one's has begun."""
    names = [r["scenario"] for r in decisions if r["episode"] is not None]
    runs = [name for k, name in enumerate(names) if k == 0 or names[k - 1] != name]
    assert runs == SCENARIOS, runs


def test_two_jobs_give_the_serial_runs_json_on_generated_scenarios(tmp_path: Path) -> None:
    # three families: each episode its own network, the map service follows it
    serial, serial_decisions = serial_run()
    parallel, decisions = run_generated(tmp_path, "jobs2", "--jobs", "2")
    assert parallel == serial
    assert_serial_order(serial_decisions)
    assert_serial_order(decisions)
    assert all(r["episode"] is None for r in decisions[: decisions.index(next(r for r in decisions if r["episode"]))])
    summary = json.loads(serial)["policies"]["giveway"]
    assert list(summary["per_family"]) == ["roundabout", "on_ramp", "t_junction"] and summary["episodes"] == 3
    assert [r["scenario"] for r in summary["per_episode"]] == SCENARIOS


def _cmdline(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
    except (FileNotFoundError, ProcessLookupError):
        return []


def _left(tag: str) -> list[str]:
    return [" ".join(_cmdline(p.pid)) for p in instance.marked(tag)]


def _services(tag: str) -> int:
    """How many of the mark's processes are a pipeline's router or services."""
    return sum(bool({"serve", "router"} & set(_cmdline(p.pid))) for p in instance.marked(tag))


@pytest.mark.parametrize(
    ("how", "rc"),
    [(signal.SIGINT, 130), (signal.SIGKILL, -signal.SIGKILL)],
    ids=["ctrl-c", "eval-killed"],
)
def test_ctrl_c_or_a_killed_eval_leaves_no_worker_and_no_pipeline(tmp_path: Path, how, rc) -> None:
    tag = f"jobs-{uuid.uuid4().hex[:8]}"
    # enough episodes that the run is still going when it is stopped, however fast it is
    proc = _eval(
        tmp_path, "int", "--suite", "left_turn", "--episodes", "40", "--seed", "1",
        "--policy", "giveway", "--jobs", "2", "--json", str(tmp_path / "x.json"), tag=tag,
    )
    try:
        # both workers' routers, map, prediction, decider and FSM
        assert wait_until(lambda: _services(tag) >= 10, timeout=120), _left(tag)
        if how == signal.SIGINT:
            os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        else:
            proc.kill()  # the eval alone, outright: its workers and their pipelines are orphans
        code, err = _finish(proc, timeout=60)
        assert code == rc, err[-3000:]
        assert wait_until(lambda: not instance.marked(tag), timeout=30), _left(tag)
    finally:
        if proc.poll() is None:
            proc.kill()


def test_a_workers_failure_fails_the_run_and_stops_every_pipeline(tmp_path: Path) -> None:
    tag = f"jobs-{uuid.uuid4().hex[:8]}"
    rc, err = _finish(_eval(
        tmp_path, "fail", *EPISODES, "--policy", "giveway", "--jobs", "2",
        "--pipeline-set", "decider:no_such_parameter=1", "--json", str(tmp_path / "x.json"), tag=tag,
    ))
    assert rc == 1, err[-3000:]
    assert "policy giveway: job" in err and "decider" in err, err[-3000:]
    assert not (tmp_path / "x.json").exists()
    # the workers' routers close their Zenoh sessions on SIGTERM: seconds on a loaded machine
    assert wait_until(lambda: not instance.marked(tag), timeout=60), _left(tag)
