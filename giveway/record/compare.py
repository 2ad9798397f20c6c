"""Recorded answers against new ones (pure: plain dicts in, a report out).

An answer is a message of an output stream (``decision/yield``, ``behavior/state``) with
the source stamp of the ObjectList behind it. Answers are matched by stream and source
stamp (each lockstep step has its own); the FSM's heartbeat repeats its last state, so the
first answer per source is the one compared. Two answers are the same when their payloads
are equal but for ``source_seq`` (the new run's inputs went out with new sequence numbers;
``recorded_seq`` in a report names the recorded one).
"""

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

IGNORED_FIELDS = frozenset({"source_seq"})
ORDER = {"decision/yield": 0, "behavior/state": 1}  # items of one source: the pipeline's order
STAMP_DIGITS = 6  # source stamps are matched to the µs


@dataclass(frozen=True)
class Answer:
    path: str  # output stream: decision/yield, behavior/state
    source_stamp: float
    source_seq: int | None  # in the recorded run's numbering
    payload: dict[str, Any]  # the message, JSON form


def first_per_source(answers: Iterable[Answer]) -> dict[tuple[str, float], Answer]:
    """The first answer of each (stream, source stamp), in the given order."""
    out: dict[tuple[str, float], Answer] = {}
    for a in answers:
        out.setdefault((a.path, round(a.source_stamp, STAMP_DIGITS)), a)
    return out


def differing_fields(a: Any, b: Any, where: str = "") -> list[str]:
    """Dotted paths where two JSON values differ (``decision.agents[2].ttc``), ignoring
    ``IGNORED_FIELDS`` at the top level."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in sorted(set(a) | set(b)):
            if not where and k in IGNORED_FIELDS:
                continue
            sub = f"{where}.{k}" if where else k
            out += differing_fields(a.get(k), b.get(k), sub) if k in a and k in b else [sub]
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where} (length {len(a)} vs {len(b)})"]
        return [p for i, (x, y) in enumerate(zip(a, b, strict=True)) for p in differing_fields(x, y, f"{where}[{i}]")]
    return [] if a == b else [where]


def critical_agent(payload: dict[str, Any]) -> tuple[int | None, float | None]:
    """The agent a decision is about and its TTC [s]: the yielded-to agent with the smallest
    TTC, else any agent with the smallest TTC; (None, None) for a behaviour state."""
    decision = payload.get("decision")
    if not isinstance(decision, dict):
        return None, None
    agents = [a for a in decision.get("agents", []) if a.get("ttc") is not None]
    yield_to = set(decision.get("yield_to", []))
    pool = [a for a in agents if a["track_id"] in yield_to] or agents
    if not pool:
        return (min(yield_to), None) if yield_to else (None, None)
    best = min(pool, key=lambda a: a["ttc"])
    return best["track_id"], best["ttc"]


def describe(answer: Answer | None) -> str:
    """``yield (agent 12, TTC 1.80 s)``, ``fail_safe (no route)``, ``YieldStop 0.00 m/s``."""
    if answer is None:
        return "no answer"
    p = answer.payload
    decision = p.get("decision")
    if isinstance(decision, dict):
        kind = decision.get("kind", "?")
        agent, ttc = critical_agent(p)
        if kind == "fail_safe":
            return f"fail_safe ({decision.get('reason', '')})"
        if agent is not None:
            return f"{kind} (agent {agent}" + (f", TTC {ttc:.2f} s)" if ttc is not None else ")")
        return str(kind)
    if "state" in p:
        return f"{p['state']} {p.get('target_speed', 0.0):.2f} m/s"
    return "?"


def _item(key: tuple[str, float], rec: Answer | None, now: Answer | None, t0: float) -> dict[str, Any]:
    path, stamp = key
    fields = differing_fields(rec.payload, now.payload) if rec and now else []
    agent, ttc = critical_agent((rec or now).payload) if (rec or now) else (None, None)
    if rec is not None and now is not None:
        agent_now, ttc_now = critical_agent(now.payload)
        agent, ttc = (agent, ttc) if agent is not None else (agent_now, ttc_now)
    t = round(stamp - t0, 3)
    text = f"t = {t:.1f} s: {path} recorded {describe(rec)}, now {describe(now)}"
    if fields and describe(rec) == describe(now):
        text += f" ({', '.join(fields[:4])}{' ...' if len(fields) > 4 else ''} differ)"
    return {
        "t": t,
        "source_stamp": stamp,
        "stream": path,
        "recorded_seq": rec.source_seq if rec else None,
        "recorded": describe(rec),
        "now": describe(now),
        "agent": agent,
        "ttc": ttc,
        "fields": fields,
        "text": text,
    }


def compare(
    recorded: Iterable[Answer], now: Iterable[Answer], *, since: float = float("-inf"), t0: float = 0.0
) -> dict[str, Any]:
    """``{"compared", "differences", "items"}``: every recorded answer from source stamp
    ``since`` on against the new one of the same source, and new answers the recording does
    not have (from ``since`` up to the last recorded one). ``t0`` [s] is subtracted from
    stamps in the items' ``t`` (e.g. 60 for giveway demo: simulation time)."""
    rec, new = first_per_source(recorded), first_per_source(now)
    keys = sorted(k for k in rec if k[1] >= since)
    last = keys[-1][1] if keys else since
    extra = sorted(k for k in new if k not in rec and since <= k[1] <= last)
    items = [
        _item(k, rec.get(k), new.get(k), t0)
        for k in sorted(set(keys) | set(extra), key=lambda k: (k[1], ORDER.get(k[0], 9), k[0]))
        if k not in rec or k not in new or differing_fields(rec[k].payload, new[k].payload)
    ]
    return {"compared": len(keys), "differences": len(items), "items": items}


def settled_from(stamps: Iterable[float], restart_gap: float) -> float:
    """The first stamp after the recording's first jump of more than ``restart_gap`` [s]
    (the services restart there: the bridge's warm-up makes one after the pipeline came up,
    so what came before is start-up timing); the first stamp when there is none."""
    ordered = sorted(stamps)
    for before, after in zip(ordered, ordered[1:], strict=False):
        if after - before > restart_gap:
            return after
    return ordered[0] if ordered else float("-inf")
