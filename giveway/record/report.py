"""The explaining figure of a recorded episode (``--report DIR``): read the recording, take the
episode after its warm-up, draw it (giveway.record.figure)."""

from pathlib import Path

from giveway.record.compare import settled_from
from giveway.record.episode_data import episode_data
from giveway.record.figure import render
from giveway.record.reader import read

RESTART_GAP = 5.0  # [s] the services' restart_gap: the warm-up's jump is larger
EPISODE_GAP = 100.0  # [s] a jump this large in pipeline time is the next episode (eval: stamp_gap 1000 s)


def episode_spans(stamps: list[float], *, restart_gap: float = RESTART_GAP,
                  episode_gap: float = EPISODE_GAP) -> list[tuple[float, float]]:
    """(since, until) of every episode in a recording's ObjectList stamps: split where the
    stamps jump by more than ``episode_gap``, each from after its warm-up's restart jump."""
    ordered = sorted(stamps)
    chunks: list[list[float]] = []
    for s in ordered:
        if not chunks or s - chunks[-1][-1] > episode_gap:
            chunks.append([])
        chunks[-1].append(s)
    return [(settled_from(c, restart_gap), c[-1]) for c in chunks]


def episode_figures(mcap: Path, outs: list[Path], *, titles: list[str], t0s: list[float]) -> list[Path]:
    """One figure per episode of a recording of several (eval): the k-th episode into
    ``outs[k]``; episodes beyond the lists are not drawn."""
    messages = read(mcap)
    stamps = [r.envelope.stamp for r in messages if r.stream.path == "perception/objects"]
    drawn = []
    for (since, until), out, title, t0 in zip(episode_spans(stamps), outs, titles, t0s, strict=False):
        data = episode_data(messages, since=since, until=until, t0=t0)
        out.parent.mkdir(parents=True, exist_ok=True)
        drawn.append(render(data, out, title))
    return drawn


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
