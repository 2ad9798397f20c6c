"""The pipeline as child processes: a router, the map, prediction, decider and FSM services.

Each child is ``python -m giveway.cli <service> serve ... --connect <router>``, started and
stopped through giveway.launcher.processes; they stop with SIGTERM (Node.run closes cleanly
on it) and are killed if they do not within a grace time. By default the services run with
the closed loop's settings (closed_loop.yaml).
"""

import subprocess
from pathlib import Path

from giveway.launcher import processes
from giveway.sim import closed_loop

SERVICES = (("prediction", "prediction"), ("decider", "yield_decider"), ("fsm", "fsm"))


class Stack:
    """``settings``: extra command-line arguments per service (default: the closed loop's,
    ``closed_loop.load().flags()``). ``die_with_parent``: the kernel stops every child when
    the thread that started it ends (a parallel eval's worker killed outright leaves none)."""

    def __init__(
        self,
        logdir: Path,
        *,
        vehicle: str = "ego",
        settings: dict[str, tuple[str, ...]] | None = None,
        die_with_parent: bool = False,
    ) -> None:
        self.logdir = Path(logdir)
        self.logdir.mkdir(parents=True, exist_ok=True)
        self.vehicle = vehicle
        self.die_with_parent = die_with_parent
        self.settings = closed_loop.load().flags() if settings is None else settings
        self.endpoint = ""
        self.procs: dict[str, subprocess.Popen] = {}
        self.map_net: Path | None = None

    def _start(self, name: str, *args: str) -> subprocess.Popen:
        proc = processes.spawn(
            processes.giveway_argv(*args),
            log=self.logdir / f"{name}.log",
            env={"GIVEWAY_VEHICLE": self.vehicle},
            die_with_parent=self.die_with_parent,
        )
        self.procs[name] = proc
        return proc

    def start(self, net: Path | None) -> str:
        """Router first (the services connect to it), then the services, and the map service
        on ``net`` unless it is None (the caller publishes a map); returns the router endpoint."""
        self.endpoint = f"tcp/127.0.0.1:{processes.free_port()}"
        router = self._start("router", "router", "--listen", self.endpoint)
        processes.wait_for_port(self.endpoint, router, what="the router")
        for name, _ in SERVICES:
            self._start(name, name, "serve", "--connect", self.endpoint, *self.settings.get(name, ()))
        if net is not None:
            self.serve_map(net)
        return self.endpoint

    def serve_map(self, net: Path, *args: str) -> None:
        """(Re)start the map service on ``net`` (with the map service's ``args``, e.g. a
        Lanelet2 map's ``--origin``); the other services keep running."""
        if self.map_net == net and self.alive("map"):
            return
        self._stop("map")
        self._start("map", "map", "serve", str(net), *args, "--connect", self.endpoint)
        self.map_net = net

    def alive(self, name: str) -> bool:
        proc = self.procs.get(name)
        return proc is not None and proc.poll() is None

    def dead(self) -> list[str]:
        return [
            f"{n} (exit {p.returncode}, log {self.logdir / (n + '.log')})"
            for n, p in self.procs.items()
            if p.poll() is not None
        ]

    def _stop(self, name: str, grace: float = 5.0) -> None:
        proc = self.procs.pop(name, None)
        if proc is not None:
            processes.stop([proc], grace=grace)

    def rss_mb(self, field: str = "VmRSS") -> dict[str, float]:
        """[MiB] resident memory of every service (``VmHWM``: its peak so far); nan once exited."""
        return {
            name: processes.rss_mb(proc.pid, field) for name, proc in self.procs.items() if name != "router"
        }

    def stop(self) -> None:
        """Services first, the router last, so nobody loses its router while closing."""
        services = [self.procs.pop(n) for n in [n for n in self.procs if n != "router"]]
        processes.stop(services)
        self._stop("router")

    def __enter__(self) -> "Stack":
        return self

    def __exit__(self, *_: object) -> None:
        self.stop()
