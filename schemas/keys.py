"""The one registry of Zenoh key expressions.

Layout: ``giveway/<vehicle>/<stream path>/@v<major>``. The last chunk is a
verbatim chunk (Zenoh key-expression RFC): ``@v1`` is matched only by ``@v1``,
never by ``*`` or ``**``, so a v2 consumer can never receive v1 data by a
wildcard, while ``giveway/<vehicle>/**/@v1`` records every v1 stream of a vehicle.
A path registered at several major versions has one key per version
(``prediction/objects/@v1`` and ``.../@v2``); a path alone names the version the
pipeline uses (``STREAMS``).
Liveliness tokens live outside the versioned space: ``giveway/<vehicle>/alive/<service>``.
"""

import re
from dataclasses import dataclass

from giveway.schemas.registry import QUERIES, STREAMS, Stream, stream_version

_CHUNK = re.compile(r"^[A-Za-z0-9_\-]{1,64}$")


@dataclass(frozen=True)
class KeySpace:
    vehicle: str = "ego"

    def __post_init__(self) -> None:
        if not _CHUNK.match(self.vehicle):
            raise ValueError(
                f"vehicle id {self.vehicle!r} must be 1-64 characters of letters, digits, '_' or '-'"
            )

    def stream(self, stream: Stream | str, major: int | None = None) -> str:
        """Key of a stream: a ``Stream``, or a path at ``major`` (default: the pipeline's version)."""
        s = stream_version(stream, major) if isinstance(stream, str) else stream
        if s.path == "diagnostics":
            raise ValueError("diagnostics keys are per service: use KeySpace.diagnostics(service)")
        return f"giveway/{self.vehicle}/{s.path}/@v{s.major}"

    def diagnostics(self, service: str) -> str:
        _check_service(service)
        return f"giveway/{self.vehicle}/diagnostics/{service}/@v{STREAMS['diagnostics'].major}"

    def all_diagnostics(self) -> str:
        return f"giveway/{self.vehicle}/diagnostics/*/@v{STREAMS['diagnostics'].major}"

    def query(self, path: str) -> str:
        if path not in QUERIES:
            raise KeyError(f"unknown query {path!r}; known: {sorted(QUERIES)}")
        return f"giveway/{self.vehicle}/{path}/@v1"

    def all_streams(self, major: int = 1) -> str:
        """Every stream of this vehicle at one major version (for recorders)."""
        return f"giveway/{self.vehicle}/**/@v{major}"

    def liveliness(self, service: str) -> str:
        _check_service(service)
        return f"giveway/{self.vehicle}/alive/{service}"

    def all_liveliness(self) -> str:
        return f"giveway/{self.vehicle}/alive/*"


def _check_service(service: str) -> None:
    if not _CHUNK.match(service):
        raise ValueError(f"service name {service!r} must be letters, digits, '_' or '-'")
