"""A source run again from t = 0 while the services run on, through the real prediction,
decider and fsm processes over Zenoh: the pipeline takes it as a new drive and answers it.

Before, prediction rejected such ObjectLists as stale or out of order until the new time
passed the old one, so the second run went unanswered (and the pipeline stayed fail-safe)
until the services were restarted.
"""

import re

from giveway.bench.pipeline import run_pipeline, start_stack

AGENTS, RATE, SECONDS, WARMUP = 5, 10.0, 4.0, 3.0  # stamps 0 to 6.9 s: past restart_gap (5 s)


def test_a_source_run_again_from_t0_is_answered_as_a_new_drive(tmp_path):
    stack = start_stack(str(tmp_path))
    try:
        first = run_pipeline(stack, AGENTS, rate=RATE, seconds=SECONDS, warmup=WARMUP)
        assert first.latencies_ms, "the first run was not answered"
        again = run_pipeline(stack, AGENTS, rate=RATE, seconds=SECONDS, warmup=WARMUP)
        exits = {name: p.poll() for name, p in stack.procs.items()}
    finally:
        stack.stop()
    logs = {p.stem: p.read_text() for p in tmp_path.glob("*.log")}
    assert all(code is None for code in exits.values()), (exits, {n: t[-2000:] for n, t in logs.items()})
    # Its measured ObjectLists (after its own 3 s warm-up) come long after the restart (0.2 s):
    # answered as the first run's were, not lost as stale.
    assert len(again.latencies_ms) >= 0.9 * again.sent, (len(again.latencies_ms), again.sent)
    # each service took it as a restart (the first run's start at t = 0 was none)
    for service in ("prediction", "decider", "fsm"):
        assert len(re.findall(r"\bINFO\s+restart\b", logs[service])) == 1, (service, logs[service][-3000:])
