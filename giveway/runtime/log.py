"""Structured logs: one line per event, ``key=value`` for people or JSON for machines.

``GIVEWAY_LOG_FORMAT=json`` switches to JSON lines; ``GIVEWAY_LOG_LEVEL`` filters.
"""

import json
import os
import sys
import threading
import time
from typing import Any, TextIO

_LEVELS = {"debug": 10, "info": 20, "warning": 30, "error": 40}


class Logger:
    def __init__(self, service: str, stream: TextIO | None = None) -> None:
        self.service = service
        self._stream = stream or sys.stderr
        self._json = os.environ.get("GIVEWAY_LOG_FORMAT", "text") == "json"
        self._min = _LEVELS.get(os.environ.get("GIVEWAY_LOG_LEVEL", "info").lower(), 20)
        self._lock = threading.Lock()

    def enabled(self, level: str) -> bool:
        """Whether ``level`` is logged: callers skip measuring what would not be written."""
        return _LEVELS[level] >= self._min

    def debug(self, event: str, **fields: Any) -> None:
        self._emit("debug", event, fields)

    def info(self, event: str, **fields: Any) -> None:
        self._emit("info", event, fields)

    def warning(self, event: str, **fields: Any) -> None:
        self._emit("warning", event, fields)

    def error(self, event: str, **fields: Any) -> None:
        self._emit("error", event, fields)

    def _emit(self, level: str, event: str, fields: dict[str, Any]) -> None:
        if _LEVELS[level] < self._min:
            return
        now = time.time()
        if self._json:
            record = {"ts": now, "service": self.service, "level": level, "event": event, **fields}
            line = json.dumps(record, default=str)
        else:
            stamp = time.strftime("%H:%M:%S", time.localtime(now)) + f".{int(now % 1 * 1000):03d}"
            kv = " ".join(f"{k}={_fmt(v)}" for k, v in fields.items())
            line = f"{stamp} {self.service:<13} {level.upper():<7} {event}" + (f" {kv}" if kv else "")
        with self._lock:
            # one write per line: with PYTHONUNBUFFERED, print() writes the text and its
            # newline separately, and a process sharing the file can land in between
            self._stream.write(line + "\n")
            self._stream.flush()


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.3f}"
    text = str(value)
    return f'"{text}"' if " " in text else text
