"""Recorded traffic: every vehicle's states over time, read from a recording file.

A reader turns a file into a :class:`Recording` (the tracks by id, each with its states in
time order) or raises :class:`TracksError` naming the file, the row and the column of the
first thing wrong with it. Readers sit behind :data:`READERS`, so other layouts (SUMO's FCD
output, the project's own recordings) slot in beside the CSV of drone-recorded
intersection datasets without touching what consumes a Recording.

Pure: no Zenoh, no clock.
"""

import csv
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from giveway.schemas.v1 import TrackedObject
from giveway.schemas.v1.objects import ObjectClass

# The CSV layout: one row per vehicle per frame; x, y [m] in the map's projected frame,
# vx, vy [m/s], psi_rad [rad] the heading, length, width [m], timestamp_ms [ms].
CSV_COLUMNS = (
    "track_id", "frame_id", "timestamp_ms", "agent_type", "x", "y", "vx", "vy", "psi_rad", "length", "width",
)
_INTS = ("track_id", "frame_id", "timestamp_ms")
_FLOATS = ("x", "y", "vx", "vy", "psi_rad", "length", "width")
# agent_type as datasets write it -> the object class of TrackedObject; anything else is "unknown"
AGENT_CLASSES: dict[str, ObjectClass] = {
    "car": "car", "van": "car", "truck": "truck", "trailer": "truck", "bus": "bus",
    "motorcycle": "motorcycle", "bicycle": "bicycle", "pedestrian": "pedestrian",
    "pedestrian/bicycle": "pedestrian",
}
MAX_LENGTH, MAX_WIDTH, MAX_SPEED = 30.0, 5.0, 100.0  # [m], [m], [m/s]: TrackedObject's bounds


class TracksError(ValueError):
    """What is wrong in a recording, and where: ``row`` counts the file's lines from 1 (the
    header is row 1), ``column`` names the column (None for the row as a whole)."""

    def __init__(self, path: str, row: int | None, column: str | None, problem: str) -> None:
        self.path, self.row, self.column, self.problem = path, row, column, problem
        where = path if row is None else f"{path}, row {row}"
        if column is not None:
            where += f", column {column}"
        super().__init__(f"{where}: {problem}")


@dataclass(frozen=True)
class Track:
    """One vehicle's recorded states, in time order; its size is that of its first row."""

    track_id: int
    object_class: ObjectClass
    length: float  # [m]
    width: float  # [m]
    t: np.ndarray  # [s] (n,), increasing
    x: np.ndarray  # [m]
    y: np.ndarray  # [m]
    vx: np.ndarray  # [m/s]
    vy: np.ndarray  # [m/s]
    yaw: np.ndarray  # [rad]
    frames: np.ndarray  # frame_id of each state

    @property
    def start(self) -> float:
        return float(self.t[0])

    @property
    def end(self) -> float:
        return float(self.t[-1])

    def state_at(self, t: float) -> TrackedObject | None:
        """The state at ``t`` [s], linear between the two recorded states around it (the
        heading along the shorter arc); None before the first or after the last."""
        if not self.start <= t <= self.end:
            return None
        k = int(np.searchsorted(self.t, t, side="right")) - 1
        k = min(k, len(self.t) - 2) if len(self.t) > 1 else 0
        span = float(self.t[k + 1] - self.t[k]) if len(self.t) > 1 else 0.0
        w = 0.0 if span == 0.0 else (t - float(self.t[k])) / span

        def lerp(a: np.ndarray) -> float:
            return float(a[k]) if w == 0.0 else float(a[k] + w * (a[k + 1] - a[k]))

        yaw = float(self.yaw[k])
        if w:
            yaw += w * math.remainder(float(self.yaw[k + 1]) - yaw, math.tau)
        return TrackedObject(
            track_id=self.track_id,
            x=lerp(self.x),
            y=lerp(self.y),
            yaw=math.remainder(yaw, math.tau),
            v=math.hypot(lerp(self.vx), lerp(self.vy)),
            width=self.width,
            length=self.length,
            object_class=self.object_class,
        )


@dataclass(frozen=True)
class Recording:
    """The tracks of one recording by id; ``source`` names the file."""

    source: str
    tracks: dict[int, Track]

    @property
    def start(self) -> float:
        return min(t.start for t in self.tracks.values())

    @property
    def end(self) -> float:
        return max(t.end for t in self.tracks.values())

    def objects_at(self, t: float, *, exclude: Iterable[int] = ()) -> list[TrackedObject]:
        """Every recorded vehicle present at ``t`` [s] but those in ``exclude`` (ego's own
        track), by track id."""
        skip = set(exclude)
        out = (track.state_at(t) for tid, track in sorted(self.tracks.items()) if tid not in skip)
        return [o for o in out if o is not None]


class TrackReader(Protocol):
    def read(self, path: str | Path) -> Recording: ...


class CsvTracks:
    """The CSV layout of :data:`CSV_COLUMNS` (a header row naming them, in any order, other
    columns ignored)."""

    def read(self, path: str | Path) -> Recording:
        name = str(path)
        try:
            with open(path, newline="") as f:
                rows = list(_rows(name, csv.reader(f)))
        except OSError as exc:
            raise TracksError(name, None, None, f"cannot read it: {exc.strerror or exc}") from exc
        except (csv.Error, UnicodeDecodeError) as exc:
            raise TracksError(name, None, None, f"not a CSV file: {exc}") from exc
        if not rows:
            raise TracksError(name, None, None, "no rows after the header")
        return Recording(source=name, tracks=_tracks(name, rows))


READERS: dict[str, TrackReader] = {"csv": CsvTracks()}


def read_tracks(path: str | Path, layout: str = "csv") -> Recording:
    """The recording at ``path`` in ``layout`` (a key of :data:`READERS`)."""
    if layout not in READERS:
        raise TracksError(str(path), None, None, f"unknown layout {layout!r} (known: {', '.join(sorted(READERS))})")
    return READERS[layout].read(path)


@dataclass(frozen=True)
class _Row:
    line: int
    track_id: int
    frame_id: int
    t: float  # [s]
    object_class: ObjectClass
    x: float
    y: float
    vx: float
    vy: float
    yaw: float
    length: float
    width: float


def _rows(name: str, reader: Iterator[list[str]]) -> Iterator[_Row]:
    header = next(reader, None)
    if header is None:
        raise TracksError(name, 1, None, "empty file: expected a header row")
    header = [h.strip() for h in header]
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise TracksError(name, 1, None, f"header lacks column(s) {', '.join(missing)}")
    at = {c: header.index(c) for c in CSV_COLUMNS}
    for line, fields in enumerate(reader, start=2):
        if not fields or all(not f.strip() for f in fields):
            continue
        if len(fields) != len(header):
            raise TracksError(name, line, None, f"{len(fields)} fields, the header has {len(header)}")
        yield _row(name, line, {c: fields[i].strip() for c, i in at.items()})


def _row(name: str, line: int, cell: dict[str, str]) -> _Row:
    ints = {c: _int(name, line, c, cell[c]) for c in _INTS}
    floats = {c: _float(name, line, c, cell[c]) for c in _FLOATS}
    for column, limit in (("length", MAX_LENGTH), ("width", MAX_WIDTH)):
        if not 0.0 < floats[column] <= limit:
            raise TracksError(name, line, column, f"{floats[column]} m is not in (0, {limit}] m")
    speed = math.hypot(floats["vx"], floats["vy"])
    if speed > MAX_SPEED:
        raise TracksError(name, line, "vx", f"speed {speed:.1f} m/s (vx, vy) is above {MAX_SPEED} m/s")
    return _Row(
        line=line,
        track_id=ints["track_id"],
        frame_id=ints["frame_id"],
        t=ints["timestamp_ms"] / 1000.0,
        object_class=AGENT_CLASSES.get(cell["agent_type"].lower(), "unknown"),
        x=floats["x"],
        y=floats["y"],
        vx=floats["vx"],
        vy=floats["vy"],
        yaw=floats["psi_rad"],
        length=floats["length"],
        width=floats["width"],
    )


def _int(name: str, line: int, column: str, text: str) -> int:
    try:
        value = float(text)
    except ValueError:
        raise TracksError(name, line, column, f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value == int(value)):
        raise TracksError(name, line, column, f"{text!r} is not a whole number")
    if not 0 <= value < 2**31 and column != "timestamp_ms":
        raise TracksError(name, line, column, f"{text} is not in [0, 2^31)")
    if value < 0:
        raise TracksError(name, line, column, f"{text} is negative")
    return int(value)


def _float(name: str, line: int, column: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise TracksError(name, line, column, f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise TracksError(name, line, column, f"{text!r} is not a finite number")
    return value


def _tracks(name: str, rows: list[_Row]) -> dict[int, Track]:
    by_id: dict[int, list[_Row]] = {}
    for row in rows:
        by_id.setdefault(row.track_id, []).append(row)
    tracks = {}
    for tid, own in sorted(by_id.items()):
        own.sort(key=lambda r: (r.t, r.line))
        for a, b in zip(own, own[1:], strict=False):
            if b.t == a.t:
                problem = f"track {tid} has a second state at {b.t * 1000:.0f} ms (row {a.line})"
                raise TracksError(name, b.line, "timestamp_ms", problem)
        first = own[0]
        tracks[tid] = Track(
            track_id=tid,
            object_class=first.object_class,
            length=first.length,
            width=first.width,
            **{k: np.array([getattr(r, k) for r in own], dtype=float) for k in ("t", "x", "y", "vx", "vy", "yaw")},
            frames=np.array([r.frame_id for r in own], dtype=np.int64),
        )
    return tracks


def write_csv(recording: Recording, path: str | Path, *, agent_types: dict[int, str] | None = None) -> None:
    """``recording`` in the CSV layout, rows by frame time then track id (``agent_types``
    per track id, default each track's object class), so that :class:`CsvTracks` reads the
    same recording back."""
    rows = []
    for tid, tr in recording.tracks.items():
        kind = (agent_types or {}).get(tid, tr.object_class)
        for k in range(len(tr.t)):
            rows.append((float(tr.t[k]), tid, int(tr.frames[k]), kind, k, tr))
    rows.sort(key=lambda r: (r[0], r[1]))
    with open(path, "w", newline="") as f:
        out = csv.writer(f)
        out.writerow(CSV_COLUMNS)
        for t, tid, frame, kind, k, tr in rows:
            out.writerow(
                [tid, frame, round(t * 1000.0), kind]
                + [repr(float(a[k])) for a in (tr.x, tr.y, tr.vx, tr.vy, tr.yaw)]
                + [repr(tr.length), repr(tr.width)]
            )
