"""One Linux network namespace per computer of a placement, joined by a switch.

Layout: a namespace ``<tag>sw`` holds a Linux bridge; each computer's namespace
``<tag><computer>`` has ``eth0`` (its placement address) whose veth peer ``p<i>``
is a port of that bridge. All addresses and links live inside namespaces created
here, so nothing reaches the host's own network. Cutting a computer off the
vehicle network = taking its switch port down (:meth:`VehicleNet.set_link`).
"""

import ipaddress
import os
import secrets
import subprocess

from giveway.launcher.placement import Placement


class NetnsError(RuntimeError):
    pass


def _ip(*args: str) -> None:
    result = subprocess.run(["ip", *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise NetnsError(f"ip {' '.join(args)}: {result.stderr.strip() or result.returncode}")


def available() -> str | None:
    """None when namespaces can be made here, else why not."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    if subprocess.run(["which", "ip"], capture_output=True).returncode != 0:
        return "iproute2 (`ip`) is not installed"
    return None


class VehicleNet:
    def __init__(self, placement: Placement, tag: str | None = None) -> None:
        self.placement = placement
        # Names are global: `giveway up` gives the launch's tag (from the placement, so that a
        # later launch finds what a crashed one left); without one, a random tag keeps
        # concurrent users apart.
        self.tag = tag or f"gw{secrets.token_hex(3)}"
        self.switch = f"{self.tag}sw"
        self.namespaces = {name: f"{self.tag}{name}" for name in placement.computers}
        self.ports = {name: f"p{i}" for i, name in enumerate(placement.computers)}
        self._made: list[str] = []

    def up(self) -> None:
        reason = available()
        if reason:
            raise NetnsError(reason)
        prefix = ipaddress.IPv4Network(self.placement.subnet).prefixlen
        try:
            self._add_ns(self.switch)
            _ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
            _ip("-n", self.switch, "link", "set", "br0", "up")
            for name, ns in self.namespaces.items():
                self._add_ns(ns)
                port = self.ports[name]
                _ip(
                    "link",
                    "add",
                    "name",
                    port,
                    "netns",
                    self.switch,
                    "type",
                    "veth",
                    "peer",
                    "name",
                    "eth0",
                    "netns",
                    ns,
                )
                _ip("-n", self.switch, "link", "set", port, "master", "br0")
                _ip("-n", self.switch, "link", "set", port, "up")
                address = self.placement.computers[name].address
                _ip("-n", ns, "addr", "add", f"{address}/{prefix}", "dev", "eth0")
                _ip("-n", ns, "link", "set", "eth0", "up")
                _ip("-n", ns, "link", "set", "lo", "up")
        except Exception:
            self.down()
            raise

    def _add_ns(self, ns: str) -> None:
        _ip("netns", "add", ns)
        self._made.append(ns)

    def exec_prefix(self, computer: str) -> list[str]:
        return ["ip", "netns", "exec", self.namespaces[computer]]

    def set_link(self, computer: str, up: bool) -> None:
        """Connect (up) or cut (down) one computer from the vehicle network."""
        _ip("-n", self.switch, "link", "set", self.ports[computer], "up" if up else "down")

    def down(self) -> None:
        """Delete every namespace made here (their veths and bridge go with them)."""
        for ns in reversed(self._made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self._made.clear()

    def __enter__(self) -> "VehicleNet":
        self.up()
        return self

    def __exit__(self, *_: object) -> None:
        self.down()
