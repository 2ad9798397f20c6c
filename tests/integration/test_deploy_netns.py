"""Computers as network namespaces: routers mesh across a switch; a cut link isolates one."""

import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import wait_until

from giveway.launcher import netns
from giveway.launcher.placement import DEPLOY, load_placement

pytestmark = [
    pytest.mark.root,
    pytest.mark.skipif(netns.available() is not None, reason=f"{netns.available()}"),
]

ROUTER_CFG = str(DEPLOY / "zenoh" / "router.json5")

# A client in one namespace: publish (pub) or print what arrives (sub) on one key.
CLIENT = """
import sys, time, zenoh, json
role, endpoint = sys.argv[1], sys.argv[2]
cfg = zenoh.Config()
cfg.insert_json5("mode", '"client"')
cfg.insert_json5("connect/endpoints", json.dumps([endpoint]))
cfg.insert_json5("scouting/multicast/enabled", "false")
cfg.insert_json5("connect/timeout_ms", "-1")  # the router may not listen yet
s = zenoh.open(cfg)
if role == "pub":
    i = 0
    while True:
        s.put("giveway/test/tick", str(i)); i += 1; time.sleep(0.05)
else:
    s.declare_subscriber("giveway/test/tick", lambda x: print(x.payload.to_string(), flush=True))
    while True: time.sleep(1)
"""


def test_namespaces_are_made_and_removed(tmp_path: Path) -> None:
    placement = load_placement(DEPLOY / "placement" / "three-computers.yaml")
    net = netns.VehicleNet(placement)
    with net:
        listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
        assert all(ns in listed for ns in [*net.namespaces.values(), net.switch])
        addr = subprocess.run(
            [*net.exec_prefix("planning"), "ip", "-j", "addr", "show", "eth0"],
            capture_output=True,
            text=True,
        ).stdout
        assert placement.computers["planning"].address in addr
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert not any(ns in listed for ns in [*net.namespaces.values(), net.switch])


def test_router_mesh_across_namespaces_survives_a_link_cut(processes, tmp_path: Path) -> None:
    placement = load_placement(DEPLOY / "placement" / "three-computers.yaml")
    with netns.VehicleNet(placement) as net:
        for c in placement.computers:
            argv = [
                *net.exec_prefix(c),
                sys.executable,
                "-m",
                "giveway.cli",
                "router",
                "--listen",
                placement.router_endpoint(c),
                "--zenoh",
                ROUTER_CFG,
            ]
            for other in placement.peers_of(c):
                argv += ["--connect", placement.router_endpoint(other)]
            processes.start(argv, name=f"router-{c}")
        pub = [
            *net.exec_prefix("sensing"),
            sys.executable,
            "-c",
            CLIENT,
            "pub",
            placement.router_endpoint("sensing"),
        ]
        sub = [
            *net.exec_prefix("control"),
            sys.executable,
            "-c",
            CLIENT,
            "sub",
            placement.router_endpoint("control"),
        ]
        processes.start(pub, name="pub")
        proc = processes.start(sub, name="sub")

        def ticks() -> list[int]:
            return [int(x) for x in processes.log_of(proc).split() if x.isdigit()]

        assert wait_until(lambda: len(ticks()) > 5, timeout=15), (
            "no data crossed from sensing to control"
        )
        net.set_link("control", up=False)
        time.sleep(0.3)  # in flight before the cut
        before = len(ticks())
        time.sleep(1.0)
        assert len(ticks()) == before, "data reached a computer whose link is down"
        net.set_link("control", up=True)
        assert wait_until(lambda: len(ticks()) > before + 5, timeout=20), (
            "data did not resume after the link came back"
        )
        processes.stop_all()
