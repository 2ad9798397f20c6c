"""Mutual TLS between computers and Zenoh access control per service identity.

Identity = the common name (CN) of a certificate signed by the vehicle's CA. A
service's CN is its liveliness name (``yield_decider``, ``fsm``, ...); routers are
``router-<computer>``. Routers accept only TLS links with a client certificate
(``enable_mtls``), so a process without one cannot join. Access control runs in the
routers with ``default_permission: deny``; publications are allowed per key and
per CN from the stream registry's ``producer``, so only the yield decider may put
``decision/yield`` and only the FSM ``behavior/state`` (and nobody may put a stream
it does not produce). Everything else a pipeline needs (subscribing, querying,
liveliness) stays open to every authenticated identity.

``make_pki`` creates test certificates with the ``openssl`` command line (the
``cryptography`` package is not a dependency).
"""

import ipaddress
import json
import shutil
import subprocess
from dataclasses import dataclass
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


@dataclass(frozen=True)
class Identity:
    name: str
    cert: Path
    key: Path


@dataclass(frozen=True)
class Pki:
    ca: Path
    identities: dict[str, Identity]

    def __getitem__(self, name: str) -> Identity:
        return self.identities[name]


def _openssl(*args: str, cwd: Path) -> None:
    done = subprocess.run(["openssl", *args], cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"openssl {' '.join(args[:2])} failed: {done.stderr.strip()}")


def make_pki(
    directory: str | Path, names: list[str], addresses: list[str] | None = None, days: int = 2
) -> Pki:
    """A CA and one certificate per name (CN = name; SANs: the name, localhost, ``addresses``)."""
    if shutil.which("openssl") is None:
        raise RuntimeError("the openssl command is needed to make certificates")
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    _make_ca(d, days)
    ips = ["127.0.0.1", *(addresses or [])]
    for ip in ips:
        ipaddress.ip_address(ip)
    identities = {name: _make_identity(d, name, ips=ips, days=days) for name in names}
    return Pki(d / "ca.pem", identities)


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


def _make_identity(d: Path, name: str, *, ips: list[str], days: int) -> Identity:
    """``name``'s key and its certificate signed by the CA in ``d``."""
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
    _openssl("req", "-new", "-key", f"{name}.key", "-subj", f"/CN={name}", "-out", f"{name}.csr", cwd=d)
    san = ",".join([f"DNS:{name}", "DNS:localhost", *(f"IP:{ip}" for ip in ips)])
    (d / f"{name}.ext").write_text(
        f"subjectAltName={san}\nbasicConstraints=critical,CA:FALSE\n"
        "keyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\n"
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
    return Identity(name, d / f"{name}.pem", d / f"{name}.key")


def tls_section(ca: Path, me: Identity | None, *, listen: bool) -> dict[str, Any]:
    """``transport/link/tls`` of a router (``listen``) or a client; no identity: no certificate."""
    tls: dict[str, Any] = {"root_ca_certificate": str(ca), "enable_mtls": True}
    if me is not None:
        tls |= {"connect_private_key": str(me.key), "connect_certificate": str(me.cert)}
        if listen:
            tls |= {"listen_private_key": str(me.key), "listen_certificate": str(me.cert)}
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


# What a producer may send: its publications, their deletion, query replies, liveliness.
PRODUCE_MESSAGES = ["put", "delete", "reply", "liveliness_token"]
# Reading, asking and declaring interest.
READ_MESSAGES = [
    "declare_subscriber",
    "declare_queryable",
    "query",
    "declare_liveliness_subscriber",
    "liveliness_query",
]


def access_control(routers: list[str], vehicle: str = "*") -> dict[str, Any]:
    """The routers' ``access_control`` section (see the module docstring)."""
    anyone_known = [*SERVICE_IDS, *OBSERVERS, *routers]
    subjects: list[dict[str, Any]] = [
        {"id": "authenticated", "cert_common_names": anyone_known},
        {"id": "routers", "cert_common_names": list(routers)},
    ]
    everything = ["**", "@/**"] + [
        f"giveway/{vehicle}/**/@v{m}{tail}" for m in MAJORS for tail in ("", "/**", "/@adv/**")
    ]
    rules = [
        # Reading, asking and declaring interest: every authenticated identity.
        _allow("read", ["ingress", "egress"], READ_MESSAGES, everything),
        # What arrives from another router was checked by that router: let it through.
        _allow("transit", ["ingress", "egress"], PRODUCE_MESSAGES, everything),
    ]
    policies: list[dict[str, Any]] = [
        {"id": "authenticated-read", "rules": ["read"], "subjects": ["authenticated"]},
        {"id": "routers-transit", "rules": ["transit"], "subjects": ["routers"]},
    ]
    # Ingress only: a router hands a publication to its subscribers' faces too (egress);
    # the rule is about who produced it, so the producer's ingress check is what matters.
    producers = [(s, PRODUCE_MESSAGES, _produced_keys(s, vehicle)) for s in SERVICE_IDS]
    producers += [(o, ["put", "liveliness_token"], _own_keys(o, vehicle)) for o in OBSERVERS]
    for identity, messages, keys in producers:
        rules.append(_allow(f"produce-{identity}", ["ingress"], messages, keys))
        subjects.append({"id": f"id-{identity}", "cert_common_names": [identity]})
        policies.append(
            {
                "id": f"{identity}-produces",
                "rules": [f"produce-{identity}"],
                "subjects": [f"id-{identity}"],
            }
        )
    # Delivery to subscribers: egress of anything that passed an ingress check.
    rules.append(_allow("deliver", ["egress"], PRODUCE_MESSAGES, everything))
    policies.append(
        {"id": "deliver-to-authenticated", "rules": ["deliver"], "subjects": ["authenticated"]}
    )
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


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
    return {
        "mode": "router",
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tls": tls_section(pki.ca, pki[router], listen=True)}},
        "access_control": access_control(routers, vehicle),
    }


def client_config(pki: Pki, identity: str | None) -> dict[str, Any]:
    return {
        "mode": "client",
        "scouting": {"multicast": {"enabled": False}},
        "transport": {
            "link": {"tls": tls_section(pki.ca, pki[identity] if identity else None, listen=False)}
        },
    }


def write_config(config: dict[str, Any], path: str | Path) -> Path:
    path = Path(path)
    path.write_text(json.dumps(config, indent=2))
    return path
