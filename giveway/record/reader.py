"""A recording read back: every message of its schema'd channels, decoded with the schema
its channel names (the ``mcap`` library reads the file)."""

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from mcap.reader import make_reader

from giveway.record.channels import MESSAGE_ENCODING, path_of_key, stream_of_key
from giveway.schemas import Envelope, decode_envelope
from giveway.schemas.registry import Stream


@dataclass(frozen=True)
class Recorded:
    key: str
    path: str  # the stream path with a diagnostics service: perception/objects, diagnostics/fsm
    stream: Stream
    log_time: int  # [ns] wall clock of receipt
    data: bytes  # the envelope as it was on the wire
    envelope: Envelope


def read(file: Path, paths: Iterable[str] | None = None) -> list[Recorded]:
    """The messages of the given stream paths (all when None), in the order they were
    received. A message that does not decode raises SchemaError: a recording holds valid
    envelopes only (the rejected channels have no schema and are skipped)."""
    wanted = None if paths is None else set(paths)
    out: list[Recorded] = []
    with Path(file).open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            if schema is None or channel.message_encoding != MESSAGE_ENCODING:
                continue
            stream, path = stream_of_key(channel.topic), path_of_key(channel.topic)
            if stream is None or path is None or (wanted is not None and stream.path not in wanted):
                continue
            env = decode_envelope(message.data, stream.model, max_bytes=stream.max_bytes)
            out.append(Recorded(channel.topic, path, stream, message.log_time, message.data, env))
    return out
