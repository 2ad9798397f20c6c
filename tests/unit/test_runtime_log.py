"""Log lines and the health watcher's JSON lines share one file: each must be one write."""

import io

from giveway.runtime.log import Logger


class _Writes(io.StringIO):
    def __init__(self) -> None:
        super().__init__()
        self.calls: list[str] = []

    def write(self, s: str) -> int:
        self.calls.append(s)
        return super().write(s)


def test_every_log_line_is_written_whole_in_one_call():
    stream = _Writes()
    log = Logger("svc", stream)
    log.info("started", pid=7)
    log.warning("slow", ms=12.5)
    assert len(stream.calls) == 2
    assert all(c.endswith("\n") and c.count("\n") == 1 for c in stream.calls)
    assert "started pid=7" in stream.calls[0] and "slow ms=12.5" in stream.calls[1]
