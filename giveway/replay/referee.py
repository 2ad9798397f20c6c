"""The referee of a drive on a recording: ego's track (what it drove) against every other
recorded vehicle and the give-way lines of its route. Judges from tracks only, so a run
written with ``--tracks-out`` and read back gets the same verdict.

Pure: numpy and stdlib.
"""

import numpy as np

from giveway.geometry import arc_lengths
from giveway.replay import all_way
from giveway.replay.case import EgoCase
from giveway.replay.contact import AT_FAULT, Box, classify, occupancy, overlap, path_crossing, post_encroachment_time
from giveway.replay.judging import progress, stop_checks
from giveway.replay.params import ReplayParams
from giveway.replay.route_match import match_route
from giveway.replay.tracks import Recording, Track
from giveway.schemas.v1 import MapLanes


def _box(track: Track, k: int) -> Box:
    return Box(
        float(track.x[k]), float(track.y[k]), float(track.yaw[k]), track.length, track.width,
        float(np.hypot(track.vx[k], track.vy[k])),
    )


def collisions(ego: Track, others: dict[int, Track], params: ReplayParams) -> list[dict]:
    """The first contact of ego with each other vehicle: when, its kind, whether at fault."""
    out = []
    for tid, other in sorted(others.items()):
        for k, t in enumerate(ego.t):
            state = other.state_at(float(t))
            if state is None:
                continue
            them = Box(state.x, state.y, state.yaw, state.length, state.width, state.v)
            mine = _box(ego, k)
            if overlap(mine, them):
                kind = classify(mine, them, stopped_speed=params.stopped_speed)
                out.append({"track": tid, "t": round(float(t), 2), "kind": kind, "at_fault": AT_FAULT[kind]})
                break
    return out


def near_misses(ego: Track, others: dict[int, Track], priority: set[int], params: ReplayParams) -> list[dict]:
    """Post-encroachment times below ``pet_threshold`` with vehicles that had priority."""
    out = []
    mine = np.stack([ego.x, ego.y], axis=1)
    s_mine = arc_lengths(mine)
    for tid in sorted(priority):
        other = others[tid]
        theirs = np.stack([other.x, other.y], axis=1)
        hit = path_crossing(mine, theirs)
        if hit is None:
            continue
        a = occupancy(ego.t, s_mine, at=hit[0], half=(ego.length + other.width) / 2.0)
        b = occupancy(other.t, arc_lengths(theirs), at=hit[1], half=(other.length + ego.width) / 2.0)
        if a is None or b is None:
            continue
        pet = post_encroachment_time(a, b)
        if pet < params.pet_threshold:
            out.append({"track": tid, "pet": round(pet, 2)})
    return out



def priority_tracks(recording: Recording, case: EgoCase, lanes: MapLanes, params: ReplayParams) -> set[int]:
    """The other tracks that drove on a lane with priority over ego's give-way lines."""
    out = set()
    for tid, tr in recording.tracks.items():
        if tid == case.track.track_id:
            continue
        m = match_route(np.stack([tr.x, tr.y], axis=1), tr.yaw, lanes, max_distance=params.match_distance,
                        max_heading=params.match_heading)
        if m is not None and case.priority & set(m.lanes):
            out.add(tid)
    return out


def turn_priority(case: EgoCase, ego: Track, recording: Recording, params: ReplayParams) -> set[int]:
    """The tracks whose turn came before ``ego``'s at its all-way stops (giveway.replay.all_way)."""
    out: set[int] = set()
    for own in case.all_way:
        out |= all_way.turn_priority(ego=ego, own=own, others=case.all_way_others, recording=recording, params=params)
    return out


def priority_of(case: EgoCase, ego: Track, recording: Recording, lanes: MapLanes, params: ReplayParams) -> set[int]:
    """The tracks that had priority over ``ego`` (the drive judged): on lanes with priority
    over its give-way lines, and at its all-way stops those whose turn came before its own."""
    return priority_tracks(recording, case, lanes, params) | turn_priority(case, ego, recording, params)


def judge(case: EgoCase, ego: Track, recording: Recording, priority: set[int], params: ReplayParams) -> dict:
    """One run's verdict: collisions (at fault or not), stop lines, near misses, progress;
    ``priority``: the tracks that had priority over ego (``priority_of``)."""
    others = {tid: tr for tid, tr in recording.tracks.items() if tid != case.track.track_id}
    hits = collisions(ego, others, params)
    s = np.array([case.line.project(x, y)[0] for x, y in zip(ego.x, ego.y, strict=True)])
    v = np.hypot(ego.vx, ego.vy)
    stops = stop_checks(  # where ego's front is: the line is where the front stops
        s + ego.length / 2.0, v, {ln.id: ln.s for ln in case.lines if ln.kind in ("stop", "all_way_stop")},
        stop_speed=params.stop_speed, window=params.stop_window,
    )
    misses = [m for m in near_misses(ego, others, priority, params) if m["track"] not in {h["track"] for h in hits}]
    t_rel = ego.t - ego.t[0]
    prog = progress(
        t_rel, s, end=case.end, human_time=case.human_time,
        recording_end=recording.end - float(ego.t[0]), deadlock_after=params.deadlock_after,
    )
    at_fault = sum(h["at_fault"] for h in hits)
    violations = sum(not c.stopped for c in stops)
    success = at_fault == 0 and violations == 0 and not misses and not prog.deadlock
    return {
        "track": case.track.track_id,
        "success": success,
        "at_fault_collisions": at_fault,
        "collisions": len(hits),
        "collision_events": hits,
        "stop_violations": violations,
        "near_misses": len(misses),
        "near_miss_events": misses,
        "deadlock": prog.deadlock,
        "progress_ratio": None if prog.ratio is None else round(prog.ratio, 3),
        "time_along_path_s": None if prog.ego_time is None else round(prog.ego_time, 2),
        "human_time_s": round(prog.human_time, 2),
    }
