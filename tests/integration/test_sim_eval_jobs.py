"""`giveway eval --jobs N` with the real pipeline: the serial run's JSON, and no process left
behind after Ctrl-C or a failure (every process it starts carries a mark to find it by)."""

import json
import os
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import pytest
from conftest import REPO, wait_until

from giveway.launcher import instance
from giveway.launcher.processes import child_env

pytestmark = pytest.mark.slow
EPISODES = ["--suite", "left_turn", "--episodes", "3", "--seed", "1"]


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


def test_two_jobs_give_the_serial_runs_json(tmp_path: Path) -> None:
    outs = {}
    for jobs in ("1", "2"):
        out = tmp_path / f"jobs{jobs}.json"
        decisions = tmp_path / f"jobs{jobs}.jsonl"
        rc, err = _finish(_eval(
            tmp_path, jobs, *EPISODES, "--policy", "giveway,never-yield", "--jobs", jobs,
            "--json", str(out), "--decisions", str(decisions),
        ))
        assert rc == 0, err[-3000:]
        outs[jobs] = out.read_bytes()
        rows = [json.loads(line) for line in decisions.read_text().splitlines()]
        keys = [r["episode"] for r in rows if r["episode"] is not None]
        assert keys == sorted(keys) and set(keys) == {1000, 1001, 1002}, "episodes in the serial order"
        assert all(r["episode"] is None for r in rows[: rows.index(next(r for r in rows if r["episode"]))])
    assert outs["1"] == outs["2"]
    per_episode = json.loads(outs["2"])["policies"]["giveway"]["per_episode"]
    assert [r["episode_seed"] for r in per_episode] == [1000, 1001, 1002]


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


def test_two_jobs_give_the_serial_runs_json_on_generated_scenarios(tmp_path: Path) -> None:
    # three families: each episode its own network, the map service follows it
    outs = {}
    for jobs in ("1", "2"):
        out = tmp_path / f"gen{jobs}.json"
        rc, err = _finish(_eval(
            tmp_path, f"gen{jobs}", "--suite", "roundabout:3,on_ramp:2,u_turn:1", "--episodes", "1",
            "--policy", "giveway", "--jobs", jobs, "--json", str(out),
        ))
        assert rc == 0, err[-3000:]
        outs[jobs] = out.read_bytes()
    assert outs["1"] == outs["2"]
    summary = json.loads(outs["1"])["policies"]["giveway"]
    assert list(summary["per_family"]) == ["roundabout", "on_ramp", "u_turn"] and summary["episodes"] == 3
