"""The referee at all-way stops: which other vehicles had priority over ego in a run.

No lane of an all-way stop has priority over another; the order of arrival decides. A
vehicle had priority over ego when it stood at its line (front bumper at most
``stop_window`` before it, or ``past_line`` past it, below ``stop_speed``) before ego stood
at its own, or within ``arrival_tie`` of ego and on ego's right; and so had one that went
through its line without a stop (it is yielded to, never raced). Near misses with these
count as with a priority vehicle at a yield line. The other lines of the junction are the
all-way-stop lines within ``junction_radius`` of ego's. Pure.
"""

import math
from dataclasses import dataclass

import numpy as np

from giveway import geometry
from giveway.replay.params import ReplayParams
from giveway.replay.tracks import Recording, Track
from giveway.schemas.v1 import StopLine, StopLines

KIND = "all_way_stop"
LATERAL = 2.5  # [m] from a line's lane axis: on that approach
HEADING = math.pi / 4  # [rad] heading within this of the line's lane: on that approach
REACH = 40.0  # [m] before a line: on its approach


@dataclass(frozen=True)
class Approach:
    """One all-way-stop line: where it is and which way its lane runs."""

    line: str
    x: float
    y: float
    yaw: float

    @classmethod
    def of(cls, line: StopLine) -> "Approach":
        return cls(line.id, line.pose.x, line.pose.y, line.pose.yaw)


def junction(own: list[StopLine], stops: StopLines, radius: float) -> tuple[Approach, ...]:
    """The other all-way-stop lines within ``radius`` [m] of any of ego's ``own`` ones."""
    ids = {ln.id for ln in own}
    return tuple(
        Approach.of(s)
        for s in stops.stop_lines
        if s.kind == KIND and s.id not in ids
        and any(math.hypot(s.pose.x - o.pose.x, s.pose.y - o.pose.y) <= radius for o in own)
    )


def front_past(track: Track, line: Approach) -> tuple[np.ndarray, np.ndarray]:
    """Per state: how far the front is past ``line`` along its lane [m], and whether the
    vehicle is on that line's approach (near its axis, heading its way, not far before it)."""
    c, s = math.cos(line.yaw), math.sin(line.yaw)
    dx, dy = track.x - line.x, track.y - line.y
    past = dx * c + dy * s + track.length / 2.0
    lateral = -dx * s + dy * c
    heading = np.abs(np.remainder(track.yaw - line.yaw + math.pi, 2 * math.pi) - math.pi)
    on = (np.abs(lateral) <= LATERAL) & (heading <= HEADING) & (past >= -REACH)
    return past, on


def stood_at(track: Track, line: Approach, params: ReplayParams) -> tuple[float | None, bool]:
    """When the vehicle first stood at ``line`` [s] (None if it never did), and whether it
    went through the line (front more than ``past_line`` past it) at all."""
    past, on = front_past(track, line)
    v = np.hypot(track.vx, track.vy)
    at = on & (past >= -params.stop_window) & (past <= params.past_line) & (v < params.stop_speed)
    through = bool((on[:-1] & (past[:-1] <= params.past_line) & (past[1:] > params.past_line)).any())
    return (float(track.t[np.argmax(at)]) if at.any() else None), through


def on_the_right(ego: Approach, other: Approach) -> bool:
    """Whether ``other``'s traffic comes from ego's right (giveway.geometry.approach_side)."""
    return geometry.approach_side(ego.yaw, other.yaw) == "right"


def turn_priority(
    *, ego: Track, own: Approach, others: tuple[Approach, ...], recording: Recording, params: ReplayParams
) -> set[int]:
    """The other tracks that had priority over ``ego`` (the drive judged) at its all-way-stop
    line ``own``."""
    ego_t, _ = stood_at(ego, own, params)
    out = set()
    for tid, tr in recording.tracks.items():
        if tid == ego.track_id:
            continue
        for line in others:
            t, through = stood_at(tr, line, params)
            if t is None:
                if through:
                    out.add(tid)  # through its line without a stop
                continue
            if ego_t is None or t < ego_t - params.arrival_tie:
                out.add(tid)
            elif abs(t - ego_t) <= params.arrival_tie and on_the_right(own, line):
                out.add(tid)
    return out
