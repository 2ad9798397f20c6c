"""A launch of ``giveway up``: a placement's routers and services as supervised processes.

Every computer of the placement gets a router; its services are Zenoh clients of that
router. Without ``--netns`` all computers share this machine's loopback (one free port
per router); with ``--netns`` (root) each computer is a network namespace on a private
switch. Crashed services are restarted with backoff, and so are frozen ones (their
Diagnostics or liveliness token stopped while the process still exists); liveliness shows
which are up; the launch stops services, then routers, then removes the namespaces.
Killed outright, the launcher takes its children with it and a watchdog removes what is
left (giveway.launcher.instance).
"""


import argparse
import json
import os
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from giveway.launcher import instance, processes, security
from giveway.launcher.health import WATCHER
from giveway.launcher.netns import VehicleNet
from giveway.launcher.placement import (
    DEPLOY,
    SERVICES,
    Placement,
    service_argv,
)
from giveway.launcher.supervisor import Backoff, Supervisor
from giveway.runtime.log import Logger

DEFAULT_PLACEMENT = DEPLOY / "placement" / "single.yaml"
NOT_SECURE = (
    "this placement spans several computers and runs without --secure: a message's source is a"
    " claim, not an identity, so anything that reaches a router can publish any stream as any"
    " service (deploy/README.md, 'Without --secure')"
)
ZENOH = DEPLOY / "zenoh"
HEALTH = "health"


class Launch:
    def __init__(self, placement: Placement, args: argparse.Namespace, log: Logger) -> None:
        self.placement = placement
        self.args = args
        self.log = log
        self.logdir = Path(args.logdir or tempfile.mkdtemp(prefix="giveway-up-"))
        self.stop_requested = threading.Event()
        self.alive: dict[str, bool] = {}
        self._token_gone: dict[str, float] = {}  # liveliness name -> monotonic time it went
        self.responsive: dict[str, bool] = {}  # liveliness name -> its Diagnostics come
        self.net: VehicleNet | None = None
        self.endpoints: dict[str, str] = {}
        self.pki: security.Pki | None = None
        # every process of this launch carries its tag (giveway.launcher.instance)
        self.tag = instance.tag_of(args.placement, args.name)
        self.watchdog: Any = None
        self._watchdog_pipe: int | None = None
        self.supervisor = Supervisor(Backoff(), on_event=self._on_event, env={instance.MARK: self.tag})
        self._state_lock = threading.Lock()

    # -- bookkeeping -----------------------------------------------------------------
    def _on_event(self, name: str, event: str, fields: dict) -> None:
        self.log.info(event, process=name, **fields)
        self._write_state()

    def _write_state(self) -> None:
        if not self.args.state:
            return
        with self._state_lock:
            state = {
                "tag": self.tag,
                "watchdog": self.watchdog.pid if self.watchdog else None,
                "logdir": str(self.logdir),
                "endpoints": self.endpoints,
                "switch": self.net.switch if self.net else None,
                "namespaces": self.net.namespaces if self.net else {},
                "ports": self.net.ports if self.net else {},
                "pids": {n: c.pid for n, c in self.supervisor.children.items() if c.running},
                "restarts": {n: c.restarts for n, c in self.supervisor.children.items()},
                "alive": dict(self.alive),
                "responsive": dict(self.responsive),
            }
            tmp = Path(self.args.state).with_suffix(".tmp")
            tmp.write_text(json.dumps(state, indent=1))
            tmp.replace(self.args.state)

    def _prefix(self, computer: str) -> list[str]:
        return self.net.exec_prefix(computer) if self.net else []

    def _client_env(self, computer: str, identity: str) -> dict[str, str]:
        config = ZENOH / "client.json5"
        if self.pki is not None:
            config = security.write_config(
                security.client_config(self.pki, identity),
                self.logdir / "zenoh" / f"client-{identity}.json5",
            )
        return {
            "GIVEWAY_VEHICLE": self.placement.vehicle,
            # each stream only from the producer the registry names (a claim without --secure)
            "GIVEWAY_CHECK_SOURCES": "1",
            "GIVEWAY_ZENOH_MODE": "client",
            "GIVEWAY_ZENOH_CONNECT": self.endpoints[computer],
            "GIVEWAY_ZENOH_CONFIG": str(config),
        }

    def _router_config(self, computer: str) -> Path:
        if self.pki is None:
            return ZENOH / "router.json5"
        routers = [f"router-{c}" for c in self.placement.computers]
        config = security.router_config(
            self.pki, f"router-{computer}", routers, self.placement.vehicle
        )
        return security.write_config(config, self.logdir / "zenoh" / f"router-{computer}.json5")

    # -- lifecycle -------------------------------------------------------------------
    def run(self) -> int:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: self.stop_requested.set())
        self.log.info(
            "placement",
            file=self.args.placement,
            netns=self.args.netns,
            logdir=str(self.logdir),
            computers=json.dumps(self.placement.summary()),
        )
        if len(self.placement.computers) > 1 and not self.args.secure:
            self.log.warning("not_secure", why=NOT_SECURE)
        try:
            self._claim()
            self._bring_up()
            if not self._wait_ready():
                return 1
            if self.args.episodes <= 0:
                self.stop_requested.wait()
                return 0
            return self._episodes()
        finally:
            self._shut_down()

    def _claim(self) -> None:
        """Refuse while this placement (and name) runs; reclaim what a dead launch of it left;
        start the watchdog that cleans up after this one if it dies."""
        running = instance.running_launcher(self.tag)
        if running is not None:
            raise instance.AlreadyRunning(
                f"{self.args.placement} already runs (launcher pid {running.pid}): stop it with"
                f" `giveway down --placement {self.args.placement}"
                + (f" --name {self.args.name}`" if self.args.name else "`")
                + ", or start this one with another --name"
            )
        left = instance.clean(self.tag)
        if left["processes"] or left["namespaces"]:
            self.log.warning("reclaimed", processes=len(left["processes"]),
                             namespaces=",".join(left["namespaces"]) or "none")
        self.watchdog, self._watchdog_pipe = instance.start_watchdog(self.tag, self.logdir / "watchdog.log")
        me, dog = instance.Proc.of(os.getpid()), instance.Proc.of(self.watchdog.pid)
        instance.write_record(self.tag, {
            "placement": str(Path(self.args.placement).resolve()),
            "name": self.args.name,
            "logdir": str(self.logdir),
            "launcher": {"pid": me.pid, "start": me.start} if me else None,
            "watchdog": {"pid": dog.pid, "start": dog.start} if dog else None,
        })

    def _release(self) -> None:
        """A clean end: the watchdog is told so and ends without cleaning anything."""
        if self.watchdog is None:
            return
        try:
            os.write(self._watchdog_pipe, b"exit\n")
        except OSError:
            pass
        os.close(self._watchdog_pipe)
        try:
            self.watchdog.wait(timeout=10)
        except Exception:
            self.watchdog.kill()
        instance.remove_record(self.tag, os.getpid())

    def _bring_up(self) -> None:
        # Scenario network first, before anything runs: the map service serves it, and a
        # scenario that cannot be built (no netconvert) stops the launch with the reason.
        self.values = {
            "scenario": self.args.scenario,
            "seed": str(self.args.seed),
            "episode": "0",
            "clock": self.args.clock,
            "json": "",
        }
        from giveway.launcher.scenario import prepare

        self.values["map_file"] = str(
            prepare(self.logdir / "scenario", self.args.scenario, self.args.seed)
        )
        self._open_network()
        if self.args.secure:
            self._make_pki()
        self._start_routers()
        self._start_services()
        self._start_health()

    def _open_network(self) -> None:
        """The namespaces with ``--netns``, and every computer's router endpoint."""
        if self.args.netns:
            self.net = VehicleNet(self.placement, tag=self.tag)
            self.net.up()
            self.endpoints = {
                c: self.placement.router_endpoint(c) for c in self.placement.computers
            }
        else:
            self.endpoints = {
                c: f"tcp/127.0.0.1:{processes.free_port()}" for c in self.placement.computers
            }

    def _make_pki(self) -> None:
        """Test certificates for every router, service and observer; TLS endpoints."""
        (self.logdir / "zenoh").mkdir(parents=True, exist_ok=True)
        # each router's server certificate for the address it listens on, and only that
        routers = {
            f"router-{c}": [comp.address if self.net else "127.0.0.1"]
            for c, comp in self.placement.computers.items()
        }
        self.pki = security.make_pki(
            self.logdir / "pki", [*security.SERVICE_IDS, *security.OBSERVERS], routers
        )
        self.endpoints = {c: "tls/" + e.split("/", 1)[1] for c, e in self.endpoints.items()}

    def _start_routers(self) -> None:
        for computer in self.placement.computers:
            argv = processes.giveway_argv(
                "router",
                "--listen",
                self.endpoints[computer],
                "--zenoh",
                str(self._router_config(computer)),
            )
            for other in self.placement.peers_of(computer):
                argv += ["--connect", self.endpoints[other]]
            self.supervisor.start(
                f"router-{computer}",
                self._prefix(computer) + argv,
                log=self.logdir / f"router-{computer}.log",
            )

    def _service_argv(self, service: str) -> list[str]:
        """``giveway <service> ...``; with episodes, after the closed loop's settings (those of
        ``giveway eval``: giveway/sim/closed_loop.yaml), less its lockstep watchdogs: a launch
        is a deployment, whose services fail safe within their own staleness limits (a cut
        link stops ego after the FSM's decision_timeout, lockstep or not)."""
        argv = service_argv(service, self.values)
        if self.args.episodes > 0:
            from giveway.sim import closed_loop

            flags = closed_loop.load().flags(lockstep=False)
            argv += flags.get(service, ())
        return processes.giveway_argv(*argv)

    def _start_services(self) -> None:
        """Every service but the episodes' bridge, a client of its computer's router."""
        for computer, comp in self.placement.computers.items():
            for service in comp.services:
                if SERVICES[service].episodic:
                    continue
                self.supervisor.start(
                    service,
                    self._prefix(computer) + self._service_argv(service),
                    log=self.logdir / f"{service}.log",
                    env=self._client_env(computer, SERVICES[service].liveliness),
                )

    def _start_health(self) -> None:
        # Health is watched from the computer that runs the episodes: what it sees is what counts.
        watch_from = self.placement.computer_of("bridge")
        argv = [sys.executable, "-m", "giveway.launcher.health", "--watch",
                "--silent-after", str(self.args.unresponsive_after)]
        self.supervisor.start(
            HEALTH,
            self._prefix(watch_from) + argv,
            log=self.logdir / "health.log",
            env=self._client_env(watch_from, WATCHER),
        )
        threading.Thread(target=self._follow_health, daemon=True).start()
        threading.Thread(target=self._watch_tokens, daemon=True).start()

    def _follow_health(self) -> None:
        path = self.logdir / "health.log"
        while not path.exists():
            time.sleep(0.05)
        with path.open() as f:
            partial = ""
            while not self.stop_requested.is_set():
                line = partial + f.readline()
                if not line.endswith("\n"):
                    partial = line  # the watcher is still writing it: read the rest first
                    time.sleep(0.05)
                    continue
                partial = ""
                try:
                    change = json.loads(line)
                except json.JSONDecodeError:
                    continue  # the watcher's own log lines
                if not isinstance(change, dict) or "service" not in change:
                    continue
                if "diagnostics" in change:
                    self.responsive[change["service"]] = bool(change["diagnostics"])
                    self._write_state()
                if change.get("diagnostics") is False:
                    silent = float(change.get("silent_s", self.args.unresponsive_after))
                    self._unresponsive(change["service"], time.monotonic() - silent,
                                       f"no Diagnostics for {silent:.1f} s")
                if "alive" in change and self.alive.get(change["service"]) != change["alive"]:
                    self.alive[change["service"]] = change["alive"]
                    if change["alive"]:
                        self._token_gone.pop(change["service"], None)
                    else:
                        self._token_gone[change["service"]] = time.monotonic()
                    self.log.info("health", service=change["service"], alive=change["alive"])
                    self._write_state()

    def _watch_tokens(self) -> None:
        """A running service whose liveliness token has been gone for --unresponsive-after."""
        limit = self.args.unresponsive_after
        while not self.stop_requested.wait(min(0.25, limit / 4)):
            now = time.monotonic()
            for name, since in list(self._token_gone.items()):
                if now - since >= limit:
                    self._token_gone.pop(name, None)
                    self._unresponsive(name, since, f"liveliness token gone for {now - since:.1f} s")

    def _unresponsive(self, liveliness: str, since: float, why: str) -> None:
        """Restart the service of ``liveliness`` if it went silent ``since`` (monotonic) while
        running, that is after its current process started (not its last one's silence)."""
        for service, spec in SERVICES.items():
            child = self.supervisor.children.get(service)
            if spec.liveliness == liveliness and child is not None and child.started_at < since:
                self.supervisor.unresponsive(service, why)

    def _expected(self) -> list[str]:
        return [
            SERVICES[s].liveliness
            for c in self.placement.computers.values()
            for s in c.services
            if not SERVICES[s].episodic
        ]

    def _wait_ready(self) -> bool:
        deadline = time.monotonic() + self.args.ready_timeout
        while time.monotonic() < deadline and not self.stop_requested.is_set():
            if all(self.alive.get(name) for name in self._expected()):
                self.log.info("ready", services=",".join(self._expected()))
                return True
            time.sleep(0.1)
        missing = [n for n in self._expected() if not self.alive.get(n)]
        if missing:
            self.log.error("not_ready", missing=",".join(missing), logdir=str(self.logdir))
            return False
        return True

    def _episodes(self) -> int:
        bridge_on = self.placement.computer_of("bridge")
        results: list[dict[str, Any]] = []
        for k in range(self.args.episodes):
            out = self.logdir / f"episode-{k}.json"
            values = {**self.values, "episode": str(k), "json": str(out)}
            name = f"bridge-{k}"
            self.supervisor.start(
                name,
                self._prefix(bridge_on) + processes.giveway_argv(*service_argv("bridge", values)),
                log=self.logdir / f"{name}.log",
                env=self._client_env(bridge_on, SERVICES["bridge"].liveliness),
                oneshot=True,
            )
            deadline = time.monotonic() + self.args.episode_timeout
            code = None
            while code is None and time.monotonic() < deadline and not self.stop_requested.is_set():
                code = self.supervisor.wait(name, timeout=0.2)
            result = self._read_episode(k, out, code)
            results.append(result)
            self.log.info("episode", index=k, success=result["success"], code=code)
            if self.stop_requested.is_set():
                break
        success = (
            bool(results)
            and all(r["success"] for r in results)
            and len(results) == self.args.episodes
        )
        report = {
            "success": success,
            "verdict": results[-1]["verdict"] if len(results) == 1 else {"episodes": len(results)},
            "episodes": results,
            "computers": self.placement.summary(),
            "placement": self.args.placement,
            "netns": bool(self.args.netns),
            "secure": bool(self.args.secure),
            "restarts": {n: c.restarts for n, c in self.supervisor.children.items() if c.restarts},
        }
        if self.args.json_out:
            Path(self.args.json_out).write_text(json.dumps(report, indent=2))
        return 0 if success else 1

    def _read_episode(self, k: int, out: Path, code: int | None) -> dict[str, Any]:
        if out.is_file():
            try:
                data = json.loads(out.read_text())
                return {
                    "episode": k,
                    "success": bool(data.get("success")),
                    "verdict": data.get("verdict", {}),
                    "bridge_exit": code,
                }
            except json.JSONDecodeError as exc:
                problem = f"bridge wrote invalid JSON: {exc}"
        elif code is None:
            problem = "episode timed out or was interrupted"
        else:
            log = self.logdir / f"bridge-{k}.log"
            problem = f"bridge exited with {code} without a verdict (log: {log})"
        return {"episode": k, "success": False, "verdict": {"error": problem}, "bridge_exit": code}

    def _shut_down(self) -> None:
        self.stop_requested.set()
        services = [
            n for n in self.supervisor.children if not n.startswith("router-") and n != HEALTH
        ]
        routers = [n for n in self.supervisor.children if n.startswith("router-")]
        self.supervisor.stop([services, [HEALTH], routers])
        if self.net is not None:
            self.net.down()
        self._release()
        self.log.info("down", logdir=str(self.logdir))
