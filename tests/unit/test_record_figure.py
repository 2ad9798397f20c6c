"""The explaining figure: where ego stopped and went, and a PNG of the expected size from
plain data."""

import struct
from pathlib import Path

from giveway.record.episode_data import EpisodeData, stops_and_goes
from giveway.record.figure import DPI, SIZE, render
from giveway.schemas.samples import versioned_samples


def test_stops_count_after_moving_and_goes_after_a_stop():
    speeds = [0.0, 0.0, 3.0, 1.0, 0.05, 0.0, 0.0, 0.3, 2.0, 5.0, 0.0]
    assert stops_and_goes(speeds) == ([4, 10], [8])
    assert stops_and_goes([0.0, 0.0]) == ([], [])  # standing from the start is no stop


def test_render_draws_a_png_of_the_expected_size(tmp_path: Path):
    samples = versioned_samples()
    n = 30
    data = EpisodeData(
        lanes=samples["MapLanes", 1], stops=samples["StopLines", 1],
        t=[0.1 * k for k in range(n)], xy=[(1.0 * k, 0.0) for k in range(n)],
        speed=[max(0.0, 5.0 - 0.5 * k) for k in range(n)],
        state=["Forward"] * 10 + ["YieldStop"] * 20, target=[5.0] * 10 + [0.0] * 20,
        decision=["clear"] * 10 + ["yield"] * 20, min_ttc=[None] * 10 + [1.5] * 20, ttc_agent=[None] * 10 + [7] * 20,
        others={7: [(5.0, 5.0), (6.0, 4.0)]}, stop_line=samples["StopLines", 1].stop_lines[0].id,
        stopped=[10], went=[],
    )
    out = render(data, tmp_path / "f.png", "test")
    raw = out.read_bytes()
    assert raw[:8] == b"\x89PNG\r\n\x1a\n"
    assert struct.unpack(">II", raw[16:24]) == (int(SIZE[0] * DPI), int(SIZE[1] * DPI))
