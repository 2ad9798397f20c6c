"""Mutual TLS between computers and Zenoh access control per service identity.

Identity = the common name (CN) of a certificate signed by the vehicle's CA. A
service's CN is its liveliness name (``yield_decider``, ``fsm``, ...); routers are
``router-<computer>``. Certificates are not interchangeable: a service's is a client
certificate (extended key usage ``clientAuth`` only, no address), a router listens with a
server certificate (``serverAuth`` only, for its own addresses) and connects to the other
routers with a client certificate of its own, so a service's certificate cannot pass for
a router, nor a router's listening one for a client. Routers accept only TLS links with a
client certificate (``enable_mtls``), so a process without one cannot join.

Access control runs in the routers with ``default_permission: deny``, per identity:
publications per key from the stream registry's ``producer`` (only the yield decider may
put ``decision/yield``, only the FSM ``behavior/state``), reading only the streams each
identity consumes (``READS``: the decider gets ego state, route, map and predictions, the
FSM ego state and decisions, the launcher's health watcher liveliness and Diagnostics
only). Routers relay between each other what their own rules let in.

``make_pki`` creates test certificates with the ``openssl`` command line (the
``cryptography`` package is not a dependency).
"""

import ipaddress
import json
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from giveway.schemas.registry import MAJORS, QUERIES, STREAM_VERSIONS

# Registry producer name -> the identity (CN) that produces it.
PRODUCERS = {
    "map": "map",
    "sim_bridge": "sim_bridge",
    "prediction": "prediction",
    "yield_decider": "yield_decider",
    "fsm": "fsm",
}
SERVICE_IDS = tuple(PRODUCERS.values())
OBSERVERS = ("up_health",)  # read-only identities (the launcher's liveliness watcher)
# What each identity reads (stream paths, every registered major), nothing else.
READS: dict[str, tuple[str, ...]] = {
    "map": (),
    "prediction": ("map/lanes", "map/stop_lines", "perception/objects"),
    "yield_decider": ("ego/state", "ego/route", "map/lanes", "map/stop_lines", "prediction/objects"),
    "fsm": ("ego/state", "decision/yield"),
    "sim_bridge": ("behavior/state", "decision/yield", "map/stop_lines", "diagnostics"),
    "up_health": ("diagnostics",),
}
# Identities that watch the services' liveliness tokens.
LIVELINESS_WATCHERS = ("up_health",)


@dataclass(frozen=True)
class Identity:
    name: str
    cert: Path
    key: Path


@dataclass(frozen=True)
class Router:
    """A router's two certificates, both with its CN: ``server`` to listen (serverAuth, its
    addresses), ``link`` to connect to the other routers (clientAuth)."""

    server: Identity
    link: Identity


@dataclass(frozen=True)
class Pki:
    ca: Path
    identities: dict[str, Identity]  # client certificates: services and observers
    routers: dict[str, Router] = field(default_factory=dict)

    def __getitem__(self, name: str) -> Identity:
        return self.identities[name]


def _openssl(*args: str, cwd: Path) -> None:
    done = subprocess.run(["openssl", *args], cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"openssl {' '.join(args[:2])} failed: {done.stderr.strip()}")


def make_pki(
    directory: str | Path, clients: list[str], routers: dict[str, list[str]] | None = None, days: int = 2
) -> Pki:
    """A CA; a client certificate per name in ``clients`` (CN and SAN: the name); for each
    router (name -> the IP addresses it listens on) a server certificate for those addresses
    and a client certificate to connect to the other routers (both CN: the router's name)."""
    if shutil.which("openssl") is None:
        raise RuntimeError("the openssl command is needed to make certificates")
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    _make_ca(d, days)
    identities = {name: _make_identity(d, name, name, sans=[f"DNS:{name}"], usage="clientAuth", days=days)
                  for name in clients}
    made = {}
    for name, addresses in (routers or {}).items():
        for ip in addresses:
            ipaddress.ip_address(ip)
        server = _make_identity(d, name, name, sans=[f"DNS:{name}", *(f"IP:{ip}" for ip in addresses)],
                                usage="serverAuth", days=days)
        link = _make_identity(d, f"{name}-link", name, sans=[f"DNS:{name}"], usage="clientAuth", days=days)
        made[name] = Router(server, link)
    return Pki(d / "ca.pem", identities, made)


def _make_ca(d: Path, days: int) -> None:
    """``ca.key`` and the self-signed ``ca.pem`` in ``d``."""
    _openssl("ecparam", "-name", "prime256v1", "-genkey", "-noout", "-out", "ca.key", cwd=d)
    _openssl(
        "req",
        "-x509",
        "-new",
        "-key",
        "ca.key",
        "-sha256",
        "-days",
        str(days),
        "-subj",
        "/CN=giveway-ca",
        "-addext",
        "basicConstraints=critical,CA:TRUE",
        "-addext",
        "keyUsage=critical,keyCertSign,cRLSign",
        "-out",
        "ca.pem",
        cwd=d,
    )


def _make_identity(d: Path, name: str, cn: str, *, sans: list[str], usage: str, days: int) -> Identity:
    """Files ``name``.key and ``name``.pem: a certificate for ``cn`` signed by the CA in ``d``,
    good for ``usage`` only (``serverAuth`` or ``clientAuth``)."""
    # rustls wants PKCS#8 keys and end-entity certificates with SANs (CN alone is not checked).
    _openssl(
        "genpkey",
        "-algorithm",
        "EC",
        "-pkeyopt",
        "ec_paramgen_curve:prime256v1",
        "-out",
        f"{name}.key",
        cwd=d,
    )
    _openssl("req", "-new", "-key", f"{name}.key", "-subj", f"/CN={cn}", "-out", f"{name}.csr", cwd=d)
    (d / f"{name}.ext").write_text(
        f"subjectAltName={','.join(sans)}\nbasicConstraints=critical,CA:FALSE\n"
        f"keyUsage=critical,digitalSignature\nextendedKeyUsage=critical,{usage}\n"
    )
    _openssl(
        "x509",
        "-req",
        "-in",
        f"{name}.csr",
        "-CA",
        "ca.pem",
        "-CAkey",
        "ca.key",
        "-CAcreateserial",
        "-days",
        str(days),
        "-sha256",
        "-extfile",
        f"{name}.ext",
        "-out",
        f"{name}.pem",
        cwd=d,
    )
    return Identity(cn, d / f"{name}.pem", d / f"{name}.key")


def tls_section(ca: Path, me: Identity | None, *, listen: Identity | None = None) -> dict[str, Any]:
    """``transport/link/tls``: ``me`` to connect with (none: no certificate), ``listen`` to
    listen with (a router's server certificate)."""
    tls: dict[str, Any] = {"root_ca_certificate": str(ca), "enable_mtls": True}
    if me is not None:
        tls |= {"connect_private_key": str(me.key), "connect_certificate": str(me.cert)}
    if listen is not None:
        tls |= {"listen_private_key": str(listen.key), "listen_certificate": str(listen.cert)}
    return tls


def _stream_keys(path: str, vehicle: str) -> list[str]:
    """Keys of every registered major version of ``path``: a producer may serve an older
    version beside the current one (prediction/objects v1 for v1 consumers)."""
    keys: list[str] = []
    for stream in STREAM_VERSIONS[path].values():
        base = f"giveway/{vehicle}/{path}/@v{stream.major}"
        if path == "diagnostics":
            base = f"giveway/{vehicle}/diagnostics/*/@v{stream.major}"
        keys += [base, f"{base}/**"] if not stream.latched else [base, f"{base}/**", f"{base}/@adv/**"]
    return keys


# What a producer sends: its publications, their deletion, query replies, liveliness tokens,
# the queryables of its caches and answers.
PRODUCE_MESSAGES = ["put", "delete", "reply", "liveliness_token", "declare_queryable"]
# What a router sends a producer: queries to its caches and queryables, who subscribes.
SERVE_MESSAGES = ["query", "declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"]
# What a reader sends: its interest and its questions (a latched stream's history, tokens).
READ_MESSAGES = ["declare_subscriber", "query", "declare_liveliness_subscriber", "liveliness_query"]
# What a router hands a reader: the samples, the replies, the tokens it watches.
RECEIVE_MESSAGES = ["put", "delete", "reply", "liveliness_token", "declare_queryable"]
ALL_MESSAGES = sorted({*PRODUCE_MESSAGES, *SERVE_MESSAGES, *READ_MESSAGES, *RECEIVE_MESSAGES})


def access_control(routers: list[str], vehicle: str = "*") -> dict[str, Any]:
    """The routers' ``access_control`` section (see the module docstring)."""
    everything = ["**", "@/**"] + [
        f"giveway/{vehicle}/**/@v{m}{tail}" for m in MAJORS for tail in ("", "/**", "/@adv/**")
    ]
    rules = [_allow("transit", ["ingress", "egress"], ALL_MESSAGES, everything)]
    subjects: list[dict[str, Any]] = [{"id": "routers", "cert_common_names": list(routers)}]
    # What arrives from another router was checked by that router's own rules.
    policies: list[dict[str, Any]] = [{"id": "routers-transit", "rules": ["transit"], "subjects": ["routers"]}]
    for identity in (*SERVICE_IDS, *OBSERVERS):
        produced = _produced_keys(identity, vehicle) if identity in SERVICE_IDS else _own_keys(identity, vehicle)
        read = read_keys(identity, vehicle)
        # Ingress: what this identity sends; egress: what the router hands it. Who produced
        # a publication is checked where it comes in, who may read it where it goes out.
        # A producer's session sends only where it knows of a subscriber: it is told of
        # those on its keys, and of Diagnostics' readers, who subscribe to every service's.
        serve = sorted({*produced, *_stream_keys("diagnostics", vehicle)})
        own = [
            _allow(f"produce-{identity}", ["ingress"], PRODUCE_MESSAGES, produced),
            _allow(f"serve-{identity}", ["egress"], SERVE_MESSAGES, serve),
        ]
        if read:
            own += [
                _allow(f"read-{identity}", ["ingress"], READ_MESSAGES, read),
                _allow(f"receive-{identity}", ["egress"], RECEIVE_MESSAGES, read),
            ]
        rules += own
        subjects.append({"id": f"id-{identity}", "cert_common_names": [identity]})
        policies.append({"id": f"{identity}", "rules": [r["id"] for r in own], "subjects": [f"id-{identity}"]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def read_keys(identity: str, vehicle: str = "*") -> list[str]:
    """Every key ``identity`` may read: its streams (``READS``), the services' liveliness for
    a watcher, and Zenoh's own space (``@/**``: sessions and routing)."""
    keys = [k for path in READS.get(identity, ()) for k in _stream_keys(path, vehicle)]
    if identity in LIVELINESS_WATCHERS:
        keys.append(f"giveway/{vehicle}/alive/*")
    return sorted({*keys, "@/**"}) if keys else []


def _allow(rule: str, flows: list[str], messages: list[str], keys: list[str]) -> dict[str, Any]:
    return {
        "id": rule,
        "permission": "allow",
        "flows": flows,
        "messages": list(messages),
        "key_exprs": keys,
    }


def _own_keys(identity: str, vehicle: str) -> list[str]:
    """An identity's diagnostics and liveliness token."""
    return [f"giveway/{vehicle}/diagnostics/{identity}/@v1", f"giveway/{vehicle}/alive/{identity}"]


def _produced_keys(service: str, vehicle: str) -> list[str]:
    """Every key ``service`` may produce: its streams (registry ``producer``), its own keys,
    and for the map the queries it answers."""
    keys = [
        k
        for path, versions in STREAM_VERSIONS.items()
        if any(PRODUCERS.get(s.producer) == service for s in versions.values())
        for k in _stream_keys(path, vehicle)
    ]
    keys += _own_keys(service, vehicle)
    if service == "map":
        keys += [f"giveway/{vehicle}/{q}/@v1" for q in QUERIES]
    return sorted(set(keys))


def router_config(pki: Pki, router: str, routers: list[str], vehicle: str = "*") -> dict[str, Any]:
    me = pki.routers[router]
    return {
        "mode": "router",
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tls": tls_section(pki.ca, me.link, listen=me.server)}},
        "access_control": access_control(routers, vehicle),
    }


def client_config(pki: Pki, identity: str | None) -> dict[str, Any]:
    return {
        "mode": "client",
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tls": tls_section(pki.ca, pki[identity] if identity else None)}},
    }


def write_config(config: dict[str, Any], path: str | Path) -> Path:
    path = Path(path)
    path.write_text(json.dumps(config, indent=2))
    return path
