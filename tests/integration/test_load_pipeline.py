"""A shortened load test: 500 agents at 20 Hz for 10 s through the real prediction, decider and fsm.

The full run is ``python -m giveway.bench.load --agents 500 --rate 20 --seconds 60``. Here the
services must survive, keep their memory bounded and still answer; latency and drops are
printed (``pytest -s``) and drops only bounded generously, since a 2-core CI machine cannot be
expected to keep a 500-agent scene at 20 Hz.
"""

from giveway.bench.load import run_load

AGENTS, RATE, SECONDS, WARMUP = 500, 20.0, 10.0, 3.0
MAX_RSS_GROWTH_MB = (
    150.0  # after warm-up; a leak of one scene's payloads per cycle would pass this in seconds
)
MAX_PEAK_RSS_MB = 1024.0
MAX_DROP_RATIO = 0.9


def test_pipeline_survives_500_agents_at_20_hz_with_bounded_memory(tmp_path):
    report = run_load(AGENTS, RATE, SECONDS, warmup=WARMUP, logdir=str(tmp_path))
    print("\n" + "\n".join(report.lines()))

    logs = {p.stem: p.read_text()[-2000:] for p in tmp_path.glob("*.log")}
    dead = {name: code for name, code in report.exit_codes.items() if code is not None}
    assert not dead, f"services died under load: {dead}\n" + "\n".join(
        logs.get(n, "") for n in dead
    )
    assert report.sent == int(SECONDS * RATE)
    assert set(report.peak_rss_mb) == {"prediction", "decider", "fsm"}
    for name, peak in report.peak_rss_mb.items():
        assert peak < MAX_PEAK_RSS_MB, f"{name} peaked at {peak:.0f} MB"
        growth = report.rss_growth_mb[name]
        assert growth < MAX_RSS_GROWTH_MB, f"{name} grew {growth:.0f} MB after warm-up"
    assert report.answered > 0, "no ObjectList was answered by a BehaviorState under load"
    assert report.drop_ratio < MAX_DROP_RATIO, (
        f"{report.dropped} of {report.sent} ObjectLists unanswered"
    )
    assert 0.0 < report.p50_ms <= report.p99_ms <= report.max_ms
