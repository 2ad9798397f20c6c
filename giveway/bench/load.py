"""Load test: many agents at a high rate through the real prediction -> decider -> fsm processes.

``python -m giveway.bench.load --agents 500 --rate 20 --seconds 60`` starts a router and the
three per-cycle services, drives them with a synthetic scene (giveway.bench.scene) and prints,
per service, peak and growth of resident memory, whether it survived, and end-to-end latency
(ObjectList sent -> BehaviorState answering it) p50/p99/max with the number of ObjectLists
that were never answered (drops). Exit status 1 when a service died.
"""

import argparse
import math
import sys
import tempfile
from dataclasses import dataclass

from giveway.bench.pipeline import run_pipeline, start_stack
from giveway.launcher.processes import rss_mb


@dataclass(frozen=True)
class LoadReport:
    agents: int
    rate: float
    seconds: float
    sent: int
    answered: int
    p50_ms: float
    p99_ms: float
    max_ms: float
    peak_rss_mb: dict[str, float]
    router_peak_rss_mb: float  # where a backlog of unconsumed samples would pile up
    rss_growth_mb: dict[str, float]  # last sample minus the one at the end of the warm-up
    exit_codes: dict[str, int | None]  # None: still running at the end
    sizes: dict[str, int]

    @property
    def dropped(self) -> int:
        return self.sent - self.answered

    @property
    def drop_ratio(self) -> float:
        return self.dropped / self.sent if self.sent else math.nan

    @property
    def all_alive(self) -> bool:
        return all(code is None for code in self.exit_codes.values())

    def lines(self) -> list[str]:
        out = [
            f"load: {self.agents} agents at {self.rate:g} Hz for {self.seconds:g} s",
            f"latency ObjectList -> BehaviorState [ms]: p50 {self.p50_ms:.1f}  "
            f"p99 {self.p99_ms:.1f}  max {self.max_ms:.1f}",
            f"drops: {self.dropped} of {self.sent} ObjectLists unanswered "
            f"({100 * self.drop_ratio:.1f} %)",
            "service        peak RSS [MB]  RSS growth [MB]  status",
        ]
        for name, peak in self.peak_rss_mb.items():
            code = self.exit_codes.get(name)
            status = "alive" if code is None else f"DIED (exit {code})"
            growth = self.rss_growth_mb.get(name, math.nan)
            out.append(f"{name:<14} {peak:>13.1f}  {growth:>15.1f}  {status}")
        router = (
            "alive"
            if self.exit_codes.get("router") is None
            else f"DIED (exit {self.exit_codes['router']})"
        )
        out.append(f"{'router':<14} {self.router_peak_rss_mb:>13.1f}  {'':>15}  {router}")
        out.append(
            "payload sizes [B]: " + ", ".join(f"{k} {v}" for k, v in sorted(self.sizes.items()))
        )
        return out


def run_load(
    agents: int, rate: float, seconds: float, *, warmup: float = 3.0, logdir: str | None = None
) -> LoadReport:
    logdir = logdir or tempfile.mkdtemp(prefix="giveway-load-")
    stack = start_stack(logdir)
    try:
        result = run_pipeline(stack, agents, rate=rate, seconds=seconds, warmup=warmup)
        exit_codes = {name: proc.poll() for name, proc in stack.procs.items()}
        router_peak = rss_mb(stack.procs["router"].pid, "VmHWM")
    finally:
        stack.stop()
    samples = result.rss_samples
    # run_pipeline samples RSS once a second from the first cycle, warm-up included.
    settled = samples[min(int(warmup), len(samples) - 1)] if samples else {}
    growth = {name: samples[-1][name] - settled[name] for name in settled} if samples else {}
    lat = sorted(result.latencies_ms)
    return LoadReport(
        agents=agents,
        rate=rate,
        seconds=seconds,
        sent=result.sent,
        answered=len(lat),
        p50_ms=result.percentile(50),
        p99_ms=result.percentile(99),
        max_ms=lat[-1] if lat else math.nan,
        peak_rss_mb=result.peak_rss,
        router_peak_rss_mb=router_peak,
        rss_growth_mb=growth,
        exit_codes=exit_codes,
        sizes=result.sizes,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m giveway.bench.load", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--agents", type=int, default=500, help="agents in the scene (default 500)")
    parser.add_argument(
        "--rate", type=float, default=20.0, help="[Hz] ObjectList rate (default 20)"
    )
    parser.add_argument(
        "--seconds", type=float, default=60.0, help="[s] measured duration (default 60)"
    )
    parser.add_argument(
        "--warmup", type=float, default=3.0, help="[s] unmeasured start (default 3)"
    )
    parser.add_argument(
        "--logdir", default=None, help="service logs (default: a new temporary folder)"
    )
    args = parser.parse_args(argv)
    report = run_load(args.agents, args.rate, args.seconds, warmup=args.warmup, logdir=args.logdir)
    print("\n".join(report.lines()))
    return 0 if report.all_alive else 1


if __name__ == "__main__":
    sys.exit(main())
