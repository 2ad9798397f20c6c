"""The lanes of one MapLanes message by id, and the polylines of lane sequences that
re-predicting slow agents and their corridors project onto, built once per map."""

import numpy as np

from giveway import geometry
from giveway.schemas.v1 import MapLanes


class LanePolyline:
    """Concatenated centrelines of a lane sequence, with what projecting onto it needs."""

    def __init__(self, line: np.ndarray) -> None:
        self.line = line
        self.s = geometry.arc_lengths(line)
        self.ax, self.ay = line[:-1, 0].copy(), line[:-1, 1].copy()
        self.abx, self.aby = np.diff(line[:, 0]), np.diff(line[:, 1])
        self.len2 = np.maximum(self.abx * self.abx + self.aby * self.aby, 1e-12)
        self.seg_len = np.sqrt(self.len2)
        self.seg_yaw = np.arctan2(self.aby, self.abx)

    def along(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x, y [m] and segment yaw [rad] at arc lengths ``s`` (any shape); past the end of
        the line it carries on straight."""
        seg = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self.line) - 2)
        yaw = self.seg_yaw[seg]
        over = np.maximum(s - self.s[-1], 0.0)
        x = np.interp(s, self.s, self.line[:, 0]) + over * np.cos(yaw)
        y = np.interp(s, self.s, self.line[:, 1]) + over * np.sin(yaw)
        return x, y, yaw

    def arc_length(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Arc length [m] of the foot points of points ``x, y`` (as ``geometry.project``),
        without rebuilding the segments for every call."""
        dx, dy = x[:, None] - self.ax, y[:, None] - self.ay
        t = np.clip((dx * self.abx + dy * self.aby) / self.len2, 0.0, 1.0)
        dx -= t * self.abx
        dy -= t * self.aby
        seg = np.argmin(dx * dx + dy * dy, axis=1)
        return self.s[seg] + t[np.arange(len(x)), seg] * self.seg_len[seg]


class MapIndex:
    """Lanes by id and the polylines of lane sequences of one MapLanes message. The map is
    latched and immutable, so this is built once per map, not once per cycle."""

    MAX_POLYLINES = 4096

    def __init__(self, msg: MapLanes) -> None:
        self.msg = msg
        self.lanes = {lane.id: lane for lane in msg.lanes}
        self._polylines: dict[tuple[str, ...], LanePolyline | None] = {}

    def polyline(self, lane_ids: tuple[str, ...]) -> LanePolyline | None:
        """The known lanes of ``lane_ids`` end to end (None when fewer than two distinct points)."""
        if lane_ids not in self._polylines:
            if len(self._polylines) >= self.MAX_POLYLINES:
                self._polylines.clear()
            known = [self.lanes[lane] for lane in lane_ids if lane in self.lanes]
            line = np.zeros((0, 2))
            if known:
                line = np.concatenate([np.asarray(lane.waypoints, dtype=float)[:, :2] for lane in known])
                line = line[np.concatenate(([True], np.hypot(*np.diff(line, axis=0).T) > 1e-9))]
            self._polylines[lane_ids] = LanePolyline(line) if len(line) >= 2 else None
        return self._polylines[lane_ids]
