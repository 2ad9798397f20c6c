"""The trajectories' speed profile on a hand-built path with a curve: the merged profile
segments describe the same bound as the path's rows, and the core's vectorised walk over them
gives what the reference's per-row loop gives."""

import math

import numpy as np
import pytest

from giveway.services.prediction.lanes import Hypothesis
from giveway.services.prediction.motion import profiled_motion
from giveway.services.prediction.path_tables import PathTables, profile_segments
from giveway.services.prediction.reference import _profile, _profiled

DECEL = 2.0
T = np.arange(41) * 0.25


def curved_path(second_curve: bool = True) -> np.ndarray:
    """(n, 5) path table: a 60 m straight at 14 m/s, a quarter turn sampled every metre at
    its curve speed (dipping to 5.6 m/s), a straight at 14 m/s, and (optionally) a gentler
    second curve (9 m/s) and straight after it."""
    rows = [(0.0, 14.0)]
    curve = np.arange(0.0, 16.0)
    rows += [(60.0 + c, 5.0 + 9.0 * abs(c - 7.5) / 7.5) for c in curve]
    rows += [(150.0, 14.0)]
    if second_curve:
        rows += [(160.0 + c, 9.0 + 5.0 * abs(c - 5.0) / 5.0) for c in np.arange(0.0, 11.0)]
        rows += [(260.0, 14.0)]
    s, v = np.array(rows).T
    angle = np.interp(s, [60.0, 75.0], [0.0, math.pi / 2.0])
    # any geometry will do: the profile reads only s and the target speeds
    table = np.column_stack((s, s * np.cos(angle), s * np.sin(angle), angle, v))
    return table


def hypothesis(table: np.ndarray, lane: int) -> Hypothesis:
    return Hypothesis("forward", (lane,), table, math.inf, (str(lane),), ("forward", (lane,)))


def row_speed(table: np.ndarray, bound: np.ndarray, s: float) -> float:
    """The bound's speed at s read off the path's rows: segment k ends at row k + 1 and its
    bound is that row's."""
    k = min(int(np.searchsorted(table[:, 0], s, side="right")) - 1, len(table) - 2)
    return math.sqrt(max(bound[k + 1] - 2.0 * DECEL * s, 0.0))


def test_profile_segments_merge_the_rows_that_bind_nothing():
    table = curved_path()
    paths = PathTables(DECEL)
    bound = paths._speed_bound(table)
    segments, of_row = profile_segments(table, bound, DECEL)
    start, end, b, v_start, v_end = segments.T
    # The approach to each curve (its bound is the curve's slowest point) and the straights
    # merge: far fewer segments than rows, laid end to end over the whole path.
    assert len(segments) <= len(table) - 1 - 10
    assert start[0] == 0.0 and end[-1] == table[-1, 0]
    assert np.array_equal(start[1:], end[:-1])
    np.testing.assert_allclose(v_start, np.sqrt(b - 2.0 * DECEL * start))
    np.testing.assert_allclose(v_end, np.sqrt(np.maximum(b - 2.0 * DECEL * end, 0.0)))
    # Every row lies in the segment it is mapped to; the last row in the last segment.
    assert of_row[-1] == len(segments) - 1
    assert np.all(start[of_row[:-1]] <= table[:-1, 0]) and np.all(table[1:, 0] <= end[of_row[:-1]])
    # The same bound everywhere along the path.
    for s in np.linspace(0.0, table[-1, 0], 1201):
        c = min(int(np.searchsorted(start, s, side="right")) - 1, len(segments) - 1)
        assert math.sqrt(max(b[c] - 2.0 * DECEL * s, 0.0)) == pytest.approx(
            row_speed(table, bound, s), rel=1e-12, abs=1e-9
        )


@pytest.mark.parametrize(
    ("s0", "v0"),
    [
        (0.0, 14.0),  # brakes for the first curve within the horizon
        (30.0, 8.0),  # slower than the straight, faster than the curve
        (55.0, 13.0),  # already too fast for the bound here: brakes at once
        (66.5, 7.0),  # inside the curve, above its bound there
        (62.0, 4.0),  # slower than every target speed ahead: never brakes
        (140.0, 16.0),  # above every limit; reaches the path's end and waits there
    ],
)
def test_profiled_motion_matches_the_reference_walk_over_the_rows(s0, v0):
    tables = [curved_path(second_curve=False), curved_path()]
    paths = PathTables(DECEL)
    rows = paths.rows([hypothesis(t, k) for k, t in enumerate(tables)])
    table = tables[1]  # the second path: its rows sit after the first path's on the common axis
    batch = paths.batch(None, [], rows[1:], np.array([s0]))
    local = min(int(np.searchsorted(table[:, 0], s0, side="right")) - 1, len(table) - 2)
    batch.row = batch.first + local  # the pose fit's segment
    v = np.empty((1, len(T)))
    s = profiled_motion(batch, np.array([v0]), T, 0.25, np.array([True]), v)
    profile = _profile(table[:, 0].tolist(), table[:, 4].tolist(), s0, v0, DECEL)
    length = table[-1, 0]
    seg = 0
    for j, t in enumerate(T.tolist()):
        while seg < len(profile) - 1 and t >= profile[seg + 1][0]:
            seg += 1
        s_ref, v_ref = _profiled(profile[seg], t, v0, DECEL, length)
        assert s[0, j] == pytest.approx(min(s_ref, length), rel=1e-12, abs=1e-9)
        assert v[0, j] == pytest.approx(v_ref, rel=1e-12, abs=1e-9)
    if v0 == 16.0:
        assert s[0, -1] == length and v[0, -1] == 0.0
    if v0 == 4.0:
        np.testing.assert_allclose(v[0], v0)
    else:
        assert v[0].min() < v0 - 1.0
