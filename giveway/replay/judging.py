"""The referee's rules for a drive on a recording, each on plain arrays of one run.

- stop compliance: ego below ``stop_speed`` within ``stop_window`` before every stop and
  all-way-stop line it crosses;
- progress: ego's time along the recorded path against the human's, and a deadlock when ego
  is not through before the recording ends or ``deadlock_after`` after the human;
- near misses come from ``contact.post_encroachment_time`` at each crossing.

Pure: numpy and stdlib.
"""

from dataclasses import dataclass

import numpy as np

STOP_SPEED = 0.5  # [m/s] below this at a stop line counts as stopped
STOP_WINDOW = 3.0  # [m] before the line where the stop must happen
DEADLOCK_AFTER = 60.0  # [s] after the human was through


@dataclass(frozen=True)
class StopCheck:
    line: str
    at: float  # [m] the line's distance along ego's path
    crossed: bool
    stopped: bool  # crossed only after standing in the window (or never crossed)
    min_speed: float | None  # [m/s] lowest in the window, None if ego never got there


def stop_checks(
    s: np.ndarray,
    v: np.ndarray,
    lines: dict[str, float],
    *,
    stop_speed: float = STOP_SPEED,
    window: float = STOP_WINDOW,
) -> list[StopCheck]:
    """For ego's distance along its path ``s`` [m] and speed ``v`` [m/s] per step, and the
    stop lines on its path (id -> distance of the line along it [m]), whether ego stood
    before crossing each."""
    out = []
    for line, at in sorted(lines.items(), key=lambda kv: kv[1]):
        inside = (s >= at - window) & (s <= at)
        crossed = bool((s > at).any())
        if not inside.any():
            out.append(StopCheck(line, at, crossed, not crossed, None))
            continue
        first_past = int(np.argmax(s > at)) if crossed else len(s)
        before = inside[:first_past]
        low = float(v[:first_past][before].min()) if before.any() else float(v[inside].min())
        out.append(StopCheck(line, at, crossed, (not crossed) or low < stop_speed, low))
    return out


@dataclass(frozen=True)
class Progress:
    through: bool
    ego_time: float | None  # [s] from the start to the end of the path, None if not through
    human_time: float  # [s]
    ratio: float | None  # human_time / ego_time (1 = as fast as the human), None if not through
    deadlock: bool


def progress(
    t: np.ndarray,
    s: np.ndarray,
    *,
    end: float,
    human_time: float,
    recording_end: float,
    deadlock_after: float = DEADLOCK_AFTER,
) -> Progress:
    """Ego's times ``t`` [s] from its start and distance along its path ``s`` [m]: its time to
    reach ``end`` [m] (the recorded path's length) against the human's ``human_time`` [s];
    a deadlock when ego is not through by ``recording_end`` [s from ego's start] or by
    ``deadlock_after`` after the human."""
    past = np.flatnonzero(s >= end)
    limit = min(recording_end, human_time + deadlock_after)
    if past.size == 0 or t[past[0]] > limit:
        return Progress(False, None, human_time, None, True)
    k = int(past[0])
    if k == 0:
        ego_time = float(t[0])
    else:  # between the two steps around the end
        w = (end - s[k - 1]) / (s[k] - s[k - 1]) if s[k] > s[k - 1] else 1.0
        ego_time = float(t[k - 1] + w * (t[k] - t[k - 1]))
    ratio = human_time / ego_time if ego_time > 0.0 else 1.0
    return Progress(True, ego_time, human_time, ratio, False)
