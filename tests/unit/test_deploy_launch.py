"""`giveway up` before anything runs: the services' settings, the warning without --secure,
and a scenario that cannot be built (no netconvert) as one clear line."""

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from giveway.launcher import cli
from giveway.launcher.launch import Launch
from giveway.launcher.placement import DEPLOY, load_placement
from giveway.runtime.log import Logger
from giveway.sim.eval import pipeline_settings

THREE = str(DEPLOY / "placement" / "three-computers.yaml")
SINGLE = str(DEPLOY / "placement" / "single.yaml")


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    return parser.parse_args(list(argv))


def _launch(tmp_path: Path, *argv: str) -> Launch:
    args = _args("--placement", SINGLE, "--logdir", str(tmp_path), *argv)
    launch = Launch(load_placement(args.placement), args, Logger("up"))
    launch.values = {"scenario": "roundabout", "seed": "1", "episode": "0", "clock": args.clock,
                     "json": "", "map_file": "map.net.xml"}
    return launch


def _flags(argv: list[str]) -> list[str]:
    return [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]


@pytest.mark.parametrize("service", ["prediction", "decider", "fsm"])
def test_up_runs_episodes_with_the_settings_eval_uses(tmp_path: Path, service: str) -> None:
    launch = _launch(tmp_path, "--episodes", "1")
    try:
        argv = launch._service_argv(service)
        eval_flags = [f for f in _flags(list(pipeline_settings([]).get(service, ()))) if not f.startswith(WATCHDOGS)]
        assert _flags(argv) == eval_flags
        if service == "fsm":
            assert "vehicle.max_speed=36.11" in _flags(argv)
        assert not any(f.startswith(WATCHDOGS) for f in _flags(argv))
    finally:
        launch.supervisor.stop()


WATCHDOGS = ("decision_timeout=", "ego_timeout=", "prediction_timeout=")


def test_up_without_episodes_keeps_the_defaults_and_real_time_keeps_the_watchdogs(tmp_path: Path) -> None:
    plain, realtime = _launch(tmp_path), _launch(tmp_path, "--episodes", "1", "--clock", "realtime")
    try:
        assert _flags(plain._service_argv("fsm")) == []
        flags = _flags(realtime._service_argv("fsm"))
        assert "vehicle.max_speed=36.11" in flags
        assert not any(f.startswith(("decision_timeout=", "ego_timeout=")) for f in flags)
    finally:
        plain.supervisor.stop()
        realtime.supervisor.stop()


@pytest.mark.parametrize(
    ("placement", "secure", "warned"),
    [(THREE, False, True), (THREE, True, False), (SINGLE, False, False)],
    ids=["three-computers", "three-computers-secure", "one-computer"],
)
def test_up_warns_at_start_when_several_computers_run_without_secure(
    tmp_path: Path, capsys, placement: str, secure: bool, warned: bool
) -> None:
    # a scenario that does not exist stops the launch before anything is started
    argv = ["--placement", placement, "--logdir", str(tmp_path), "--scenario", "nosuch"]
    assert cli.run(_args(*argv, *(["--secure"] if secure else []))) == 2
    err = capsys.readouterr().err
    assert ("WARNING not_secure" in err) is warned, err
    assert "scenario_failed" in err and "unknown scenario 'nosuch'" in err
    assert "Traceback" not in err


def test_a_missing_netconvert_is_one_line_that_says_what_to_install(tmp_path: Path) -> None:
    empty = tmp_path / "bin"
    empty.mkdir()
    done = subprocess.run(
        [sys.executable, "-m", "giveway.cli", "up", "--placement", SINGLE, "--logdir", str(tmp_path / "logs")],
        capture_output=True, text=True, timeout=60, env={**os.environ, "PATH": str(empty)},
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr, done.stderr
    errors = [line for line in done.stderr.splitlines() if " ERROR " in line]
    assert len(errors) == 1, done.stderr
    assert "netconvert" in errors[0] and "pip install eclipse-sumo" in errors[0]
    assert not (tmp_path / "logs" / "router-main.log").exists()  # nothing was started


def test_the_health_watcher_reports_a_service_silent_once_and_heard_again() -> None:
    from giveway.launcher.health import Silence

    silence = Silence(limit=2.0)
    assert silence.heard_from("fsm", 0.0) is True
    assert silence.heard_from("fsm", 1.0) is False
    assert silence.gone_silent(2.5) == []
    assert silence.gone_silent(3.5) == [("fsm", 2.5)]
    assert silence.gone_silent(9.0) == []  # reported once
    assert silence.heard_from("fsm", 9.5) is True  # heard again: a new silence can be reported
    assert silence.gone_silent(12.0) == [("fsm", 2.5)]
