"""Wire contracts of the giveway pipeline: versioned pydantic models, the msgpack
envelope every message travels in, and the one registry of Zenoh key expressions.

Everything that crosses a process boundary is defined here; services meet only in
this package and never import each other.
"""

from giveway.schemas.envelope import Envelope, decode, decode_envelope, encode
from giveway.schemas.errors import SchemaError
from giveway.schemas.keys import KeySpace
from giveway.schemas.registry import STREAMS, Stream, stream_for_model

__all__ = [
    "Envelope",
    "KeySpace",
    "STREAMS",
    "SchemaError",
    "Stream",
    "decode",
    "decode_envelope",
    "encode",
    "stream_for_model",
]
