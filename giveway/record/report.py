"""The explaining figure of a recorded episode (``--report DIR``): read the recording, take the
episode after its warm-up, draw it (giveway.record.figure)."""

from pathlib import Path

from giveway.record.compare import settled_from
from giveway.record.episode_data import episode_data
from giveway.record.figure import render
from giveway.record.reader import read

RESTART_GAP = 5.0  # [s] the services' restart_gap: the warm-up's jump is larger


def episode_figure(mcap: Path, out: Path, *, title: str, t0: float = 60.0) -> Path:
    """The figure of the recording's episode (from after the warm-up's pipeline-time jump)
    as the PNG ``out``; ``t0`` [s] is subtracted from stamps (60: the bridge's simulation time)."""
    messages = read(mcap)
    stamps = [r.envelope.stamp for r in messages if r.stream.path == "perception/objects"]
    if not stamps:
        raise ValueError(f"{mcap} holds no ObjectList: no episode to draw")
    data = episode_data(messages, since=settled_from(stamps, RESTART_GAP), t0=t0)
    out.parent.mkdir(parents=True, exist_ok=True)
    return render(data, out, title)
