"""Why a TLS link to a router does not come up, in one line: which certificate, which CA.

Zenoh only retries (a client's session waits forever, a connect with a timeout ends in
"Unable to connect ... Timeout!") and the refusing router logs nothing. ``explain`` does
one TLS handshake of its own to the endpoint with the same files (Python's ``ssl``) and
says what failed: the router's certificate does not pass this side's CA (not signed by
it, not a server certificate, not for that address), or the router refused this side's
certificate (signed by another CA, not a client certificate, none at all).
``Node`` logs that line when its session has not opened within ``EXPLAIN_AFTER_S``.
"""

import json
import shutil
import socket
import ssl
import subprocess
from dataclasses import dataclass
from pathlib import Path

import zenoh

EXPLAIN_AFTER_S = 3.0  # [s] a client session not open by then: say why, if TLS is why


@dataclass(frozen=True)
class TlsFiles:
    ca: Path
    cert: Path | None
    key: Path | None
    verify_name: bool = True
    config: Path | None = None


def tls_files(zenoh_file: str | Path | None) -> TlsFiles | None:
    """The CA and the client certificate of a Zenoh config file, None without a CA."""
    if zenoh_file is None or not Path(zenoh_file).is_file():
        return None
    try:
        tls = json.loads(zenoh.Config.from_file(str(zenoh_file)).get_json("transport/link/tls"))
    except Exception:  # not a config this side can read: nothing to explain with
        return None
    if not tls or not tls.get("root_ca_certificate"):
        return None
    cert, key = tls.get("connect_certificate"), tls.get("connect_private_key")
    return TlsFiles(
        Path(tls["root_ca_certificate"]),
        Path(cert) if cert else None,
        Path(key) if key else None,
        tls.get("verify_name_on_connect") is not False,
        Path(zenoh_file),
    )


def describe(pem: str | Path | bytes) -> str:
    """``CN=x issued by CN=y, for client authentication`` of a PEM certificate (a file or
    its bytes); the file's name alone without the openssl command."""
    if shutil.which("openssl") is None:
        return str(pem) if not isinstance(pem, bytes) else "a certificate"
    args = ["openssl", "x509", "-noout", "-subject", "-issuer", "-ext", "extendedKeyUsage"]
    data = pem if isinstance(pem, bytes) else None
    if data is None:
        args += ["-in", str(pem)]
    done = subprocess.run(args, input=data, capture_output=True)
    if done.returncode != 0:
        return str(pem) if data is None else "a certificate"
    lines = [line.strip() for line in done.stdout.decode(errors="replace").splitlines() if line.strip()]
    fields = {k: v.replace(" = ", "=").strip() for k, _, v in (line.partition("=") for line in lines[:2])}
    usage = ", ".join(lines[3:]) if len(lines) > 3 else "any use"
    for long, short in (("TLS Web Server Authentication", "servers"), ("TLS Web Client Authentication", "clients")):
        usage = usage.replace(long, short)
    return f"{fields.get('subject', '?')}, issued by {fields.get('issuer', '?')}, for {usage}"


def explain(endpoint: str, files: TlsFiles, timeout: float = 2.0) -> str | None:
    """None if a TLS handshake with ``endpoint`` (``tls/HOST:PORT``) succeeds both ways with
    ``files``, else one line that says which certificate was refused by which side."""
    if not endpoint.startswith("tls/"):
        return None
    host, port = endpoint.split("/", 1)[1].split("#", 1)[0].rsplit(":", 1)
    host = host.strip("[]")
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    ctx.check_hostname = files.verify_name
    ctx.load_verify_locations(str(files.ca))
    mine = "no certificate"
    if files.cert is not None and files.key is not None:
        ctx.load_cert_chain(str(files.cert), str(files.key))
        mine = f"certificate {files.cert} ({describe(files.cert)})"
    try:
        raw = socket.create_connection((host, int(port)), timeout=timeout)
    except OSError as exc:
        return f"nothing accepts TCP connections on {endpoint}: {exc}"
    with raw:
        try:
            with ctx.wrap_socket(raw, server_hostname=host) as tls:
                tls.settimeout(min(1.0, timeout))
                try:
                    closed = tls.recv(1) == b""
                except TimeoutError:
                    return None  # the router waits for Zenoh's first message: accepted
                if closed:
                    return f"the router at {endpoint} closed the TLS link after the handshake, with this side's {mine}"
                return None
        except ssl.SSLCertVerificationError as exc:
            theirs = _their_certificate(host, int(port), timeout)
            return (
                f"this side refused the router's certificate at {endpoint} ({theirs}): {exc.verify_message}"
                f" (this side's CA: {files.ca})"
            )
        except ssl.SSLError as exc:
            return f"the router at {endpoint} refused this side's {mine}: {_alert(exc)} (this side's CA: {files.ca})"
        except OSError as exc:
            return f"the router at {endpoint} ended the TLS handshake with this side's {mine}: {exc}"


def _alert(exc: ssl.SSLError) -> str:
    reason = (exc.reason or str(exc)).upper()
    if "UNKNOWN_CA" in reason or "BAD_CERTIFICATE" in reason or "DECRYPT_ERROR" in reason:
        return "it is not signed by a CA the router trusts"
    if "UNSUPPORTED_CERTIFICATE" in reason:
        return "it is not a client certificate (extended key usage)"
    if "CERTIFICATE_REQUIRED" in reason or "HANDSHAKE_FAILURE" in reason:
        return "the router requires a client certificate"
    if "CERTIFICATE_EXPIRED" in reason:
        return "it has expired"
    return exc.reason or str(exc)


def _their_certificate(host: str, port: int, timeout: float) -> str:
    """What the router presents, read without checking it."""
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    ctx.check_hostname = False
    ctx.verify_mode = ssl.CERT_NONE
    try:
        with socket.create_connection((host, port), timeout=timeout) as raw, ctx.wrap_socket(raw) as tls:
            der = tls.getpeercert(binary_form=True)
    except OSError:
        return "unreadable"
    return describe(ssl.DER_cert_to_PEM_cert(der).encode()) if der else "none"
