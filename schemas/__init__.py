"""Wire contracts of the giveway pipeline: versioned pydantic models, the msgpack
envelope every message travels in, and the one registry of Zenoh key expressions.

Everything that crosses a process boundary is defined here; services meet only in
this package and never import each other.
"""

from giveway.schemas.envelope import Envelope, decode, decode_envelope, encode
from giveway.schemas.errors import SchemaError
from giveway.schemas.keys import KeySpace
from giveway.schemas.registry import STREAM_VERSIONS, STREAMS, Stream, stream_for_model, stream_version
from giveway.schemas.v1.map import same_map

__all__ = [
    "Envelope",
    "KeySpace",
    "STREAMS",
    "STREAM_VERSIONS",
    "SchemaError",
    "Stream",
    "decode",
    "decode_envelope",
    "encode",
    "same_map",
    "stream_for_model",
    "stream_version",
]
