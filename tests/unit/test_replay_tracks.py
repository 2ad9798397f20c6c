"""The recorded-traffic reader: good files give their tracks, bad ones a clear error naming
the row and the column; what write_csv writes reads back the same."""

import math

import numpy as np
import pytest

from giveway.replay.tracks import CSV_COLUMNS, TracksError, read_tracks, write_csv

HEADER = ",".join(CSV_COLUMNS)


def _file(tmp_path, *rows, header=HEADER):
    path = tmp_path / "tracks.csv"
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


GOOD = (
    "1,1,100,car,10.0,5.0,10.0,0.0,0.0,4.5,1.8",
    "2,1,100,truck,0.0,0.0,0.0,-2.0,-1.5707963,12.0,2.5",
    "1,2,200,car,11.0,5.0,10.0,0.0,0.0,4.5,1.8",
    "2,2,200,truck,0.0,-0.2,0.0,-2.0,-1.5707963,12.0,2.5",
    "1,3,300,car,12.0,5.2,10.0,2.0,0.2,4.5,1.8",
)


def test_a_good_file_gives_each_track_in_time_order(tmp_path):
    rec = read_tracks(_file(tmp_path, *GOOD))
    assert sorted(rec.tracks) == [1, 2]
    car, truck = rec.tracks[1], rec.tracks[2]
    assert car.t.tolist() == [0.1, 0.2, 0.3] and car.frames.tolist() == [1, 2, 3]
    assert (car.object_class, car.length, car.width) == ("car", 4.5, 1.8)
    assert (truck.object_class, truck.length) == ("truck", 12.0)
    assert (rec.start, rec.end) == (0.1, 0.3)


def test_states_between_frames_are_interpolated_and_none_outside_the_track(tmp_path):
    rec = read_tracks(_file(tmp_path, *GOOD))
    car = rec.tracks[1]
    mid = car.state_at(0.25)
    assert mid.x == pytest.approx(11.5) and mid.y == pytest.approx(5.1)
    assert mid.yaw == pytest.approx(0.1) and mid.v == pytest.approx(math.hypot(10.0, 1.0))
    assert car.state_at(0.3).x == pytest.approx(12.0)
    assert car.state_at(0.05) is None and car.state_at(0.31) is None
    # ego's own track is never among the objects; a track that ended is gone
    assert [o.track_id for o in rec.objects_at(0.2)] == [1, 2]
    assert [o.track_id for o in rec.objects_at(0.2, exclude=[1])] == [2]
    assert [o.track_id for o in rec.objects_at(0.3)] == [1]


def test_the_heading_is_interpolated_along_the_shorter_arc(tmp_path):
    rows = ("5,1,0,car,0,0,1,0,3.1,4,2", "5,2,100,car,0,0,1,0,-3.1,4,2")
    yaw = read_tracks(_file(tmp_path, *rows)).tracks[5].state_at(0.05).yaw
    assert abs(abs(yaw) - math.pi) < 1e-9  # through pi, not through 0


def test_columns_in_another_order_and_extra_columns_are_read(tmp_path):
    cols = ["extra", *reversed(CSV_COLUMNS)]
    values = dict(zip(CSV_COLUMNS, GOOD[0].split(","), strict=True))
    row = ",".join(["x"] + [values[c] for c in reversed(CSV_COLUMNS)])
    rec = read_tracks(_file(tmp_path, row, header=",".join(cols)))
    assert rec.tracks[1].x.tolist() == [10.0]


def test_unknown_agent_types_are_unknown_objects(tmp_path):
    rec = read_tracks(_file(tmp_path, "3,1,0,hovercraft,0,0,0,0,0,4,2", "4,1,0,Van,0,0,0,0,0,4,2"))
    assert rec.tracks[3].object_class == "unknown" and rec.tracks[4].object_class == "car"


@pytest.mark.parametrize(
    ("row", "line", "column", "needle"),
    [
        ("1,4,400,car,abc,5,1,0,0,4.5,1.8", 7, "x", "'abc' is not a number"),
        ("1,4,400,car,1,5,nan,0,0,4.5,1.8", 7, "vx", "not a finite number"),
        ("1,4,400.5,car,1,5,1,0,0,4.5,1.8", 7, "timestamp_ms", "not a whole number"),
        ("-1,4,400,car,1,5,1,0,0,4.5,1.8", 7, "track_id", "not in [0, 2^31)"),
        ("1,4,400,car,1,5,1,0,0,0,1.8", 7, "length", "is not in (0, 30.0] m"),
        ("1,4,400,car,1,5,1,0,0,4.5,9", 7, "width", "is not in (0, 5.0] m"),
        ("1,4,400,car,1,5,200,0,0,4.5,1.8", 7, "vx", "above 100.0 m/s"),
        ("1,4,400,car,1,5,1,0,0,4.5", 7, None, "10 fields, the header has 11"),
        ("1,4,300,car,1,5,1,0,0,4.5,1.8", 7, "timestamp_ms", "track 1 has a second state at 300 ms (row 6)"),
    ],
)
def test_a_bad_row_is_named_with_its_column(tmp_path, row, line, column, needle):
    with pytest.raises(TracksError) as info:
        read_tracks(_file(tmp_path, *GOOD, row))
    err = info.value
    assert (err.row, err.column) == (line, column), err
    assert needle in err.problem and str(err).startswith(f"{tmp_path / 'tracks.csv'}, row {line}")


@pytest.mark.parametrize(
    ("text", "row", "needle"),
    [
        ("", 1, "empty file"),
        ("track_id,frame_id,x,y\n1,1,0,0\n", 1, "header lacks column(s) timestamp_ms, agent_type"),
        (HEADER + "\n", None, "no rows after the header"),
    ],
)
def test_a_bad_file_is_named(tmp_path, text, row, needle):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(TracksError) as info:
        read_tracks(path)
    assert info.value.row == row and needle in str(info.value)


def test_a_missing_file_and_an_unknown_layout_are_named(tmp_path):
    with pytest.raises(TracksError, match="cannot read it"):
        read_tracks(tmp_path / "none.csv")
    with pytest.raises(TracksError, match="unknown layout 'fcd'"):
        read_tracks(_file(tmp_path, *GOOD), layout="fcd")


def test_what_write_csv_writes_reads_back_the_same(tmp_path):
    rec = read_tracks(_file(tmp_path, *GOOD))
    out = tmp_path / "out.csv"
    write_csv(rec, out)
    again = read_tracks(out)
    assert sorted(again.tracks) == sorted(rec.tracks)
    for tid, track in rec.tracks.items():
        other = again.tracks[tid]
        assert (other.object_class, other.length, other.width) == (track.object_class, track.length, track.width)
        for name in ("t", "x", "y", "vx", "vy", "yaw", "frames"):
            assert np.array_equal(getattr(other, name), getattr(track, name)), name
