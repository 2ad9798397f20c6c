"""The referee: judges an episode from SUMO's own view, never from the pipeline's.

Collisions, conflicts and time through come from SUMO's output files (collision
output, SSM device on ego, tripinfo), so anyone can re-judge a kept run without this
code. Disturbance of priority traffic and unnecessary stops need SUMO's state while
it runs: :class:`Monitor` watches each step through plain numbers handed to it.

A minimum TTC that the SSM device files under its encounter type 111 (COLLISION, "currently
unused" in SUMO's own header) is not a reading: it comes with TTC 0 while the two vehicles
stand metres apart (ego waiting at its line while a priority car passes its front at a merge)
and SUMO's collision check, which the referee reads for collisions, logs nothing. Such an
encounter is judged by its DRAC and PET alone.
"""

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from giveway.sim.params import RefereeParams


@dataclass(frozen=True)
class Conflict:
    foe: str
    min_ttc: float | None  # [s]
    max_drac: float | None  # [m/s²]
    pet: float | None  # [s]


def read_collisions(path: Path, ego: str) -> list[dict[str, str]]:
    """Every collision SUMO logged in which ego is collider or victim."""
    if not path.is_file() or path.stat().st_size == 0:
        return []
    root = ET.parse(path).getroot()
    return [
        dict(c.attrib)
        for c in root.iter("collision")
        if ego in (c.get("collider"), c.get("victim"))
    ]


SSM_COLLISION_TYPE = "111"  # SUMO's ENCOUNTER_TYPE_COLLISION


def read_ssm(path: Path) -> list[Conflict]:
    """The SSM device's conflicts of the equipped vehicle, with their extreme values (a minimum
    TTC of encounter type 111 is no reading: see the module's docstring)."""
    if not path.is_file() or path.stat().st_size == 0:
        return []
    out = []
    for c in ET.parse(path).getroot().iter("conflict"):
        ttc = c.find("minTTC")
        min_ttc = None if ttc is not None and ttc.get("type") == SSM_COLLISION_TYPE else _value(c, "minTTC")
        out.append(Conflict(c.get("foe", "?"), min_ttc, _value(c, "maxDRAC"), _value(c, "PET")))
    return out


def _value(conflict: ET.Element, tag: str) -> float | None:
    el = conflict.find(tag)
    if el is None:
        return None
    try:
        v = float(el.get("value", "nan"))
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def serious(conflicts: list[Conflict], p: RefereeParams) -> list[Conflict]:
    """Conflicts beyond the referee's thresholds (stricter than SUMO's logging thresholds)."""
    return [
        c
        for c in conflicts
        if (c.min_ttc is not None and c.min_ttc < p.ttc_threshold)
        or (c.max_drac is not None and c.max_drac > p.drac_threshold)
        or (c.pet is not None and c.pet < p.pet_threshold)
    ]


def read_trip(path: Path, ego: str) -> dict[str, float] | None:
    """Ego's tripinfo (depart, arrival, duration [s]); arrival < 0 when it never arrived."""
    if not path.is_file() or path.stat().st_size == 0:
        return None
    for t in ET.parse(path).getroot().iter("tripinfo"):
        if t.get("id") == ego:
            return {k: float(t.get(k, "-1")) for k in ("depart", "arrival", "duration")}
    return None


@dataclass
class Other:
    """One non-ego vehicle at one step, as the monitor needs it."""

    id: str
    edge: str
    lane: str
    lane_pos: float  # [m] front bumper along its lane
    lane_length: float  # [m]
    speed: float  # [m/s]
    accel: float  # [m/s²]
    leader: str | None  # vehicle ahead within the disturbance range
    leader_gap: float | None = None  # [m] to that vehicle's rear
    next_edge: str | None = None  # the edge its route takes after this one


@dataclass
class Area:
    junction: str
    stop_s: float
    exit_s: float
    foe_edges: frozenset[str]  # incoming edges with priority over ego
    foe_internal: frozenset[str]  # internal lanes of their links
    ego_edge: str
    foe_links: frozenset[tuple[str, str]] = frozenset()  # (from, to) edges of those links


@dataclass
class Monitor:
    params: RefereeParams
    areas: list[Area]
    ego: str
    disturbed: dict[str, tuple[float, float, str]] = field(
        default_factory=dict
    )  # vehicle -> (time, accel, what it saw: speed, leader and gap, so a reader can tell why)
    unnecessary_stops: list[float] = field(default_factory=list)
    justified_stops: list[float] = field(default_factory=list)
    priority: set[str] = field(default_factory=set)  # vehicles seen on a foe approach of an area
    _stopped: bool = False

    def _close_behind_ego(self, other: Other, ego_speed: float) -> bool:
        """Priority traffic following ego closely enough that ego is why it brakes: ego
        merged in front of it, within the headway or closing in faster than it could shed
        at ``disturb_decel`` before reaching it (seen: a car at 36 m/s 72 m behind ego
        merging at 27 m/s). A car far behind ego (seen: 49 m at 6.8 m/s, yielding at its
        own entry of a roundabout) or no faster than ego beyond the headway (seen: 25-36 m
        behind ego at 5-7 m/s, braking as it joins the ring from the entry before ego's)
        brakes for something else; a car that never had priority over ego (seen: one
        entering a roundabout behind circulating ego, from a later entry where it gives
        way to ego) brakes for its own merge. ``other`` has ego as its leader."""
        if other.id not in self.priority or other.leader_gap is None:
            return False
        closing = max(other.speed - ego_speed, 0.0)
        reach = self._headway(other) + closing * closing / (2.0 * self.params.disturb_decel)
        return other.leader_gap < reach

    def _headway(self, other: Other) -> float:
        """[m] how far ``disturb_headway`` reaches ahead of ``other`` at its speed."""
        return max(other.speed, 1.0) * self.params.disturb_headway

    def _following_its_leader(self, other: Other, by_id: dict[str, "Other"]) -> bool:
        """Braking behind a leader other than ego that is itself slowing down, within the
        headway: car following, which every policy's episode shows alike (seen: a car 1 s
        behind an oncoming left-turner braking for its turn). Were ego the cause, the leader
        would brake for ego first and be the disturbed one."""
        if other.leader in (None, self.ego) or other.leader_gap is None:
            return False
        leader = by_id.get(other.leader)
        return (
            leader is not None
            and leader.accel < 0.0
            and other.leader_gap < self._headway(other)
        )

    def _disturbed_by_ego(self, area: Area, other: Other, ego_speed: float) -> bool:
        """A vehicle with ego ahead on its own lanes has met ego already (ego merged in
        front of it): only following ego can make it brake. Any other is disturbed braking
        near the junction on a priority approach."""
        if other.leader == self.ego and other.leader_gap is not None:
            return self._close_behind_ego(other, ego_speed)
        return self._priority_near(area, other, self.params.disturb_range)

    def _priority_near(self, area: Area, other: Other, horizon_m: float) -> bool:
        if other.lane in area.foe_internal:
            return True
        return self._on_foe_link(area, other) and other.lane_length - other.lane_pos <= horizon_m

    @staticmethod
    def _on_foe_link(area: Area, other: Other) -> bool:
        """On an incoming edge of a foe link and taking it (a car on the same edge that turns
        off through a link that does not meet ego's is no foe)."""
        if other.edge not in area.foe_edges:
            return False
        if not area.foe_links or other.next_edge is None:
            return True
        return (other.edge, other.next_edge) in area.foe_links

    def update(
        self,
        t: float,
        ego_s: float | None,
        ego_speed: float,
        ego_has_close_leader: bool,
        others: list[Other],
    ) -> None:
        if ego_s is None:  # ego is off its route (should not happen): nothing to judge this step
            return
        p = self.params
        by_id = {o.id: o for o in others}
        self._note_priority(others)
        for area in self.areas:
            inside = area.stop_s <= ego_s <= area.exit_s + p.area_exit_distance
            if inside:
                for o in others:
                    if (
                        o.accel >= -p.disturb_decel
                        or o.id in self.disturbed
                        or o.edge == area.ego_edge
                        or self._following_its_leader(o, by_id)
                    ):
                        continue
                    if self._disturbed_by_ego(area, o, ego_speed):
                        self.disturbed[o.id] = (t, o.accel, _situation(o))
        stopped = ego_speed < p.stopped_speed
        if stopped and not self._stopped and not ego_has_close_leader:
            for area in self.areas:
                if area.stop_s - p.stop_zone <= ego_s <= area.stop_s + 1.0:
                    if any(self._within_gap(area, o) for o in others):
                        self.justified_stops.append(t)
                    else:
                        self.unnecessary_stops.append(t)
                    break
        self._stopped = stopped

    def _note_priority(self, others: list[Other]) -> None:
        """Remember every vehicle seen approaching or crossing an area through a foe link:
        the traffic ego gives way to, before and after ego merges in front of it."""
        for area in self.areas:
            for o in others:
                if o.lane in area.foe_internal or self._on_foe_link(area, o):
                    self.priority.add(o.id)

    def _within_gap(self, area: Area, o: Other) -> bool:
        if o.lane in area.foe_internal:
            return True
        if not self._on_foe_link(area, o):
            return False
        remaining = max(0.0, o.lane_length - o.lane_pos)
        return remaining / max(o.speed, 0.1) < self.params.critical_gap


def _situation(o: Other) -> str:
    ahead = f"leader {o.leader} at {o.leader_gap:.1f} m" if o.leader and o.leader_gap is not None else "no leader"
    return f"v={o.speed:.1f} m/s on {o.lane}, {ahead}"
