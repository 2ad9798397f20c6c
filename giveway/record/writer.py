"""An MCAP file of wire messages: one channel per key, registered when its first message
comes, each message written as received (``mcap`` library; this code writes no format)."""

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from mcap.writer import Writer

from giveway.record.channels import (
    MESSAGE_ENCODING,
    REJECTED_SUFFIX,
    SCHEMA_ENCODING,
    schema_bytes,
    schema_name,
    stream_of_key,
)

PROFILE = "giveway"


def visual_schema(name: str) -> tuple[str, str, bytes]:
    """(name, encoding, data) of a viewer channel's schema: Foxglove's own (protobuf file
    descriptors, from foxglove-sdk) or the plot channel's JSON Schema."""
    from giveway.record.visual import PLOT_SCHEMA

    if name == PLOT_SCHEMA["title"]:
        return name, SCHEMA_ENCODING, json.dumps(PLOT_SCHEMA).encode()
    import foxglove.messages as fx

    schema = getattr(fx, name.removeprefix("foxglove.")).get_schema()
    return schema.name, schema.encoding, bytes(schema.data)


@dataclass
class Counts:
    """What went into the file, per key: written messages, and rejected ones with the first
    few reasons."""

    written: dict[str, int] = field(default_factory=dict)
    rejected: dict[str, int] = field(default_factory=dict)
    reasons: list[str] = field(default_factory=list)
    visual: dict[str, int] = field(default_factory=dict)  # viewer channels (giveway.record.visual)

    def add(self, table: dict[str, int], key: str) -> None:
        table[key] = table.get(key, 0) + 1


class McapSink:
    """Not thread-safe: one writer thread owns it (giveway.record.recorder)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: BinaryIO = self.path.open("wb")
        self._writer = Writer(self._file)
        self._writer.start(profile=PROFILE, library="giveway")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.counts = Counts()

    def _channel(self, key: str, *, rejected: bool = False, encoding: str = MESSAGE_ENCODING) -> int:
        topic = key + REJECTED_SUFFIX if rejected else key
        if topic in self._channels:
            return self._channels[topic]
        stream = None if rejected else stream_of_key(key)
        schema_id = 0
        if stream is not None:
            name = schema_name(stream)
            if name not in self._schemas:
                self._schemas[name] = self._writer.register_schema(name, SCHEMA_ENCODING, schema_bytes(stream))
            schema_id = self._schemas[name]
        meta = {"path": key.split("/", 2)[-1]}
        if stream is not None:
            meta.update(stream=stream.path, major=str(stream.major), latched=str(stream.latched).lower())
        self._channels[topic] = self._writer.register_channel(topic, encoding, schema_id, meta)
        return self._channels[topic]

    def write(self, key: str, data: bytes, *, log_time: int, stamp: float, seq: int) -> None:
        """One valid envelope of the key's stream. ``log_time`` [ns] wall clock of receipt;
        publish time = the envelope's stamp (pipeline time) in ns; sequence = its seq mod 2^32."""
        publish = max(0, int(round(stamp * 1e9)))
        self._writer.add_message(self._channel(key), log_time, data, publish, seq & 0xFFFFFFFF)
        self.counts.add(self.counts.written, key)

    def write_visual(self, topic: str, schema: str, data: bytes, *, log_time: int) -> None:
        """One message of a viewer channel (giveway.record.visual): a Foxglove schema in
        protobuf, or the plot channel in JSON."""
        if topic not in self._channels:
            name, encoding, raw = visual_schema(schema)
            if name not in self._schemas:
                self._schemas[name] = self._writer.register_schema(name, encoding, raw)
            message_encoding = "json" if encoding == SCHEMA_ENCODING else "protobuf"
            self._channels[topic] = self._writer.register_channel(topic, message_encoding, self._schemas[name])
        self._writer.add_message(self._channels[topic], log_time, data, log_time)
        self.counts.add(self.counts.visual, topic)

    def reject(self, key: str, data: bytes, *, log_time: int, reason: str) -> None:
        """A message that is no valid envelope of its key's stream: kept on the key's
        rejected channel (no schema), counted, its reason kept (the first 20)."""
        self._writer.add_message(self._channel(key, rejected=True, encoding=""), log_time, data, log_time)
        self.counts.add(self.counts.rejected, key)
        if len(self.counts.reasons) < 20:
            self.counts.reasons.append(f"{key}: {reason}")

    def close(self, summary: dict[str, str]) -> None:
        """The recorder's own account (counts, drops) as the file's ``giveway.recording``
        metadata, then the summary section."""
        self._writer.add_metadata("giveway.recording", summary)
        self._writer.finish()
        self._file.close()
