"""The replay JSON: per policy, the runs' verdicts and their totals; with ``--ego-mode log``
the pipeline's agreement with the human at the give-way line.

Agreement (open loop): of the steps where the human stood within ``APPROACH`` before its
first give-way line while a priority vehicle was about to cross its path (from ``SOON``
before that vehicle entered the crossing until it left it), the share the decider said
``yield`` (wait); of the steps where it went — from its last standing step up to the line, or
the last ``GO_SPAN`` before the line if it never stood — the share the decider said
``clear``, ``committed`` or ``no_yield_area`` (go). Pure.
"""

import statistics

import numpy as np

from giveway.geometry import arc_lengths
from giveway.replay.contact import occupancy, path_crossing

APPROACH = 10.0  # [m] before the line
STANDING = 0.5  # [m/s]
GO = ("clear", "committed", "no_yield_area")
SOON = 6.0  # [s] before a priority vehicle enters the crossing
GO_SPAN = 1.0  # [s] before the line: a human who never stood went then


def _windows(case, recording, priority: set[int]) -> list[tuple[float, float]]:
    """Per priority vehicle whose path crosses ego's: from ``SOON`` before it enters the
    crossing until it has left it [s]."""
    ego = np.stack([case.line.points[:, 0], case.line.points[:, 1]], axis=1)
    out = []
    for tid in sorted(priority):
        tr = recording.tracks[tid]
        theirs = np.stack([tr.x, tr.y], axis=1)
        hit = path_crossing(ego, theirs)
        if hit is None:
            continue
        occ = occupancy(tr.t, arc_lengths(theirs), at=hit[1], half=(tr.length + case.track.width) / 2.0)
        if occ is not None:
            out.append((occ[0] - SOON, occ[1]))
    return out


def agreement(case, drive, recording, priority: set[int]) -> tuple[list[bool], list[bool]]:
    """(wait, go): per step of either kind, whether the decision agreed with the human."""
    if not case.lines:
        return [], []
    line = case.lines[0].s
    windows = _windows(case, recording, priority)
    s, v, t = np.array(drive.s), np.array(drive.v), np.array(drive.t)
    past = np.flatnonzero(s > line)
    cross = int(past[0]) if past.size else len(s)
    near = (s >= line - APPROACH) & (np.arange(len(s)) < cross)
    standing = np.flatnonzero(near & (v < STANDING))
    wait = [
        drive.decisions[k] == "yield"
        for k in standing
        if drive.decisions[k] is not None and any(a <= t[k] <= b for a, b in windows)
    ]
    # the human went: from its last standing step to the line, or its last GO_SPAN before it
    first_go = int(standing[-1]) + 1 if standing.size else int(np.searchsorted(t, t[min(cross, len(t) - 1)] - GO_SPAN))
    go = [drive.decisions[k] in GO for k in range(first_go, cross) if near[k] and drive.decisions[k] is not None]
    return wait, go


def summarize(runs: list[dict], *, mode: str, cases: list | None = None) -> dict:
    per_run = [{k: v for k, v in r.items() if not k.startswith("_")} for r in runs]
    n = len(runs)
    ratios = [r["progress_ratio"] for r in runs if r["progress_ratio"] is not None]
    block = {
        "runs": n,
        "success_ratio": sum(r["success"] for r in runs) / n if n else 0.0,
        "at_fault_collisions": sum(r["at_fault_collisions"] for r in runs),
        "collisions": sum(r["collisions"] for r in runs),
        "stop_violations": sum(r["stop_violations"] for r in runs),
        "near_misses": sum(r["near_misses"] for r in runs),
        "deadlocks": sum(r["deadlock"] for r in runs),
        "mean_progress_ratio": round(statistics.fmean(ratios), 3) if ratios else None,
        "agreement": None,
        "per_run": per_run,
    }
    if mode == "log":
        wait, go = [], []
        for r in runs:
            w, g = r.get("_agreement", ([], []))
            wait += w
            go += g
        block["agreement"] = {
            "go": round(float(np.mean(go)), 3) if go else None,
            "wait": round(float(np.mean(wait)), 3) if wait else None,
        }
    return block
