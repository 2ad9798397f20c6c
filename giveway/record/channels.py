"""Which stream a key carries and what a recording says about it (pure).

One MCAP channel per Zenoh key; its topic is the key itself
(``giveway/<vehicle>/<path>/@v<major>``), its message encoding ``msgpack`` (the envelope
exactly as it went over the wire), its schema the JSON Schema of that envelope with the
stream's pydantic model as ``payload``, named ``giveway.<Schema>.v<major>``.
"""

import json
import re
from typing import Any

from giveway.schemas.registry import STREAM_VERSIONS, Stream

MESSAGE_ENCODING = "msgpack"
SCHEMA_ENCODING = "jsonschema"
# A message that is no valid envelope of its key's stream goes to the key's rejected
# channel (no schema), so nothing on the bus is lost without a trace.
REJECTED_SUFFIX = "/_rejected"

_KEY = re.compile(r"^giveway/(?P<vehicle>[^/]+)/(?P<path>.+)/@v(?P<major>\d+)$")


def stream_of_key(key: str) -> Stream | None:
    """The registered stream behind a key (``diagnostics/<service>`` is ``diagnostics``);
    None for a key outside the registry."""
    m = _KEY.match(key)
    if m is None:
        return None
    path, major = m.group("path"), int(m.group("major"))
    if path.startswith("diagnostics/") and path.count("/") == 1:
        path = "diagnostics"
    return STREAM_VERSIONS.get(path, {}).get(major)


def path_of_key(key: str) -> str | None:
    """``perception/objects`` of ``giveway/ego/perception/objects/@v1`` (diagnostics keep
    their service: ``diagnostics/fsm``); None for a key of another layout."""
    m = _KEY.match(key)
    return None if m is None else m.group("path")


def schema_name(stream: Stream) -> str:
    """``giveway.PredictedObjects.v2``: the schema's name with its major version."""
    return f"giveway.{stream.schema}.v{stream.major}"


def envelope_schema(stream: Stream) -> dict[str, Any]:
    """JSON Schema of one message as it travels: the envelope, with the stream's model
    (serialization form) as its payload."""
    payload = stream.model.model_json_schema(mode="serialization", ref_template="#/$defs/{model}")
    defs = payload.pop("$defs", {})
    defs[stream.schema] = payload
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": schema_name(stream),
        "description": (
            f"giveway {stream.path} v{stream.major}.{stream.minor} in its msgpack envelope; "
            "packed numbers (PredictedObjects v2 trajectories, v3 columns) are msgpack bin of little-endian values"
        ),
        "type": "object",
        "required": ["schema", "version", "stamp", "seq", "source", "payload"],
        "additionalProperties": False,
        "properties": {
            "schema": {"const": stream.schema},
            "version": {
                "type": "array",
                "prefixItems": [{"const": stream.major}, {"type": "integer", "minimum": 0}],
                "minItems": 2,
                "maxItems": 2,
            },
            "stamp": {"type": "number", "description": "[s] pipeline time"},
            "seq": {"type": "integer", "minimum": 0},
            "source": {"type": "string", "minLength": 1},
            "session": {"type": "string", "minLength": 1, "maxLength": 64},
            "payload": {"$ref": f"#/$defs/{stream.schema}"},
        },
        "$defs": defs,
    }


def schema_bytes(stream: Stream) -> bytes:
    return json.dumps(envelope_schema(stream), sort_keys=True).encode()
