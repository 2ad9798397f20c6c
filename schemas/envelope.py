"""The msgpack envelope every message travels in.

``{"schema": name, "version": [major, minor], "stamp": s, "seq": n, "source": service,
"session": id, "payload": {...}}``. ``decode`` returns the model or raises :class:`SchemaError`
naming the field and the problem; it never returns a half-valid message.

``session`` names one run of a producer (a Node: one per service process); its ``seq``
counts up within that run only, so readers order by seq within a session. It is optional:
payloads written before it existed (the golden files) decode with ``session`` None. The
envelope has no version of its own; a reader older than ``session`` refuses an envelope
that carries it (``unknown keys``), so readers are updated before producers.
"""

from dataclasses import dataclass
from typing import Any, TypeVar

import msgpack
from pydantic import BaseModel, ValidationError

from giveway.schemas.errors import SchemaError
from giveway.schemas.registry import VERSIONS, schema_of
from giveway.schemas.v1.common import DECODE_CONTEXT

M = TypeVar("M", bound=BaseModel)

_ENVELOPE_KEYS = {"schema", "version", "stamp", "seq", "source", "payload"}
_OPTIONAL_KEYS = {"session"}
SESSION_MAX_CHARS = 64
DEFAULT_MAX_BYTES = 64 << 20


@dataclass(frozen=True)
class Envelope:
    schema: str
    major: int
    minor: int
    stamp: float
    seq: int
    source: str
    message: BaseModel
    session: str | None = None  # the producer's run; None from producers older than sessions


def encode(
    message: BaseModel, *, seq: int, source: str, stamp: float | None = None, session: str | None = None
) -> bytes:
    try:
        name, major, minor = schema_of(type(message))
    except KeyError as exc:
        raise SchemaError("<envelope>.schema", str(exc.args[0])) from None
    if stamp is None:
        stamp = float(getattr(message, "stamp", 0.0))
    body = {
        "schema": name,
        "version": [major, minor],
        "stamp": float(stamp),
        "seq": int(seq),
        "source": source,
        "payload": message.model_dump(mode="python"),
    }
    if session is not None:
        body["session"] = session
    return msgpack.packb(body, use_bin_type=True)


def decode(data: bytes, expected: type[M], *, max_bytes: int = DEFAULT_MAX_BYTES) -> M:
    env = decode_envelope(data, expected, max_bytes=max_bytes)
    return env.message  # type: ignore[return-value]


def decode_envelope(
    data: bytes, expected: type[BaseModel] | None = None, *, max_bytes: int = DEFAULT_MAX_BYTES
) -> Envelope:
    if len(data) > max_bytes:
        raise SchemaError("<bytes>", f"{len(data)} bytes exceed the stream's limit of {max_bytes}")
    try:
        body = msgpack.unpackb(data, raw=False, strict_map_key=True, use_list=True)
    except Exception as exc:  # msgpack raises several unrelated types for bad bytes
        raise SchemaError("<bytes>", f"not a msgpack document ({type(exc).__name__}: {exc})") from None
    if not isinstance(body, dict):
        raise SchemaError("<envelope>", f"expected a map, got {type(body).__name__}")
    missing = _ENVELOPE_KEYS - body.keys()
    if missing:
        raise SchemaError("<envelope>", f"missing keys {sorted(missing)}")
    extra = body.keys() - _ENVELOPE_KEYS - _OPTIONAL_KEYS
    if extra:
        raise SchemaError("<envelope>", f"unknown keys {sorted(map(str, extra))}")

    name = body["schema"]
    majors = sorted(m for n, m in VERSIONS if n == name) if isinstance(name, str) else []
    if not majors:
        raise SchemaError("<envelope>.schema", f"unknown schema {name!r}")
    if expected is not None and expected.__name__ != name:
        raise SchemaError("<envelope>.schema", f"expected {expected.__name__}, got {name}")
    version = body["version"]
    if (
        not isinstance(version, list)
        or len(version) != 2
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in version)
    ):
        raise SchemaError("<envelope>.version", f"expected [major, minor] integers, got {version!r}")
    if expected is not None:
        _, want, _ = schema_of(expected)
        if version[0] != want:
            raise SchemaError(
                "<envelope>.version",
                f"major version {version[0]} of {name} on a stream of {name} v{want} (this reader takes only v{want})",
            )
    if (name, version[0]) not in VERSIONS:
        raise SchemaError(
            "<envelope>.version",
            f"major version {version[0]} of {name} is not supported (this build reads {', '.join(map(str, majors))})",
        )
    model, minor = VERSIONS[name, version[0]]
    stamp, seq, source = body["stamp"], body["seq"], body["source"]
    number = isinstance(stamp, int | float) and not isinstance(stamp, bool)
    if not number or not (stamp == stamp) or abs(stamp) == float("inf"):
        raise SchemaError("<envelope>.stamp", f"expected a finite number, got {stamp!r}")
    if not isinstance(seq, int) or isinstance(seq, bool) or seq < 0:
        raise SchemaError("<envelope>.seq", f"expected a non-negative integer, got {seq!r}")
    if not isinstance(source, str) or not source:
        raise SchemaError("<envelope>.source", f"expected a service name, got {source!r}")
    session = body.get("session")
    if session is not None and (
        not isinstance(session, str) or not session or len(session) > SESSION_MAX_CHARS
    ):
        raise SchemaError(
            "<envelope>.session",
            f"expected a producer session id of 1-{SESSION_MAX_CHARS} characters, got {session!r:.80}",
        )
    payload = body["payload"]
    if not isinstance(payload, dict):
        raise SchemaError("payload", f"expected a map, got {type(payload).__name__}")

    message = _validate(model, payload, newer_minor=version[1] > minor)
    return Envelope(name, version[0], version[1], float(stamp), seq, source, message, session)


def _validate(model: type[BaseModel], payload: dict[str, Any], *, newer_minor: bool) -> BaseModel:
    # A newer minor version may only add optional fields: a tolerant reader drops
    # exactly those unknown fields and validates the rest strictly.
    for _ in range(64):
        try:
            return _checked(model, payload)
        except ValidationError as exc:
            errors = exc.errors()
            unknown = [e["loc"] for e in errors if e["type"] == "extra_forbidden"]
            if newer_minor and unknown and len(unknown) == len(errors):
                for loc in unknown:
                    _delete(payload, loc)
                continue
            first = errors[0]
            where = "payload" + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in first["loc"])
            more = f" (and {len(errors) - 1} more problems)" if len(errors) > 1 else ""
            raise SchemaError(where, f"{first['msg']}{more}") from None
    raise SchemaError("payload", "too many unknown fields from a newer minor version")


def _checked(model: type[BaseModel], payload: dict[str, Any]) -> BaseModel:
    """The payload validated with the bulk checks (DECODE_CONTEXT); where they refuse it,
    validated again item by item, which says where the problem is."""
    try:
        return model.model_validate(payload, context=DECODE_CONTEXT)
    except ValidationError as bulk:
        model.model_validate(payload)
        raise bulk from None  # what the items' checks let pass, the bulk check still refuses


def _delete(obj: Any, loc: tuple[Any, ...]) -> None:
    for part in loc[:-1]:
        # Discriminated unions put the tag into the location: it is no key of the payload.
        if isinstance(obj, dict) and part not in obj:
            continue
        obj = obj[part]
    del obj[loc[-1]]
