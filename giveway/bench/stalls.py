"""How often this machine takes the CPU away from a busy thread, measured in the bench's run.

On a shared VM the hypervisor stops a vCPU now and then for milliseconds at a time; the guest
counts that time as the thread's own (its CPU clock runs on), so neither wall-clock nor CPU
time of a timed cycle tells such a pause from work. A loop that only reads the clock sees
every pause as a gap between two readings: the rate and length of those gaps is the
machine's share of any per-cycle tail figure measured beside it.
"""

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# [s] a gap between two clock readings of a busy loop longer than this is a pause (a reading
# takes well under a microsecond)
PAUSE_S = 0.001


@dataclass(frozen=True)
class Stalls:
    seconds: float  # [s] how long the loop ran
    gaps_ms: list[float]  # every pause longer than PAUSE_S [ms]

    @property
    def per_second(self) -> float:
        return len(self.gaps_ms) / self.seconds

    @property
    def lost_share(self) -> float:
        """Share of the time the loop did not run."""
        return sum(self.gaps_ms) / 1e3 / self.seconds

    def hit_share(self, cycle_ms: float) -> float:
        """Expected share of cycles of ``cycle_ms`` [ms] that a pause falls into (pauses as
        independent arrivals at the measured rate; each hit cycle takes that pause longer)."""
        return 1.0 - float(np.exp(-self.per_second * cycle_ms / 1e3))

    def summary(self) -> dict[str, float]:
        gaps = np.array(self.gaps_ms) if self.gaps_ms else np.zeros(1)
        return {
            "seconds": self.seconds,
            "pauses_per_s": self.per_second,
            "lost_share": self.lost_share,
            "pause_p50_ms": float(np.median(gaps)),
            "pause_max_ms": float(gaps.max()),
        }

    def line(self) -> str:
        s = self.summary()
        return (
            f"machine: {s['pauses_per_s']:.1f} pauses/s > {PAUSE_S * 1e3:.0f} ms in a busy loop "
            f"({100 * s['lost_share']:.1f} % of {s['seconds']:.0f} s lost; pause p50 {s['pause_p50_ms']:.1f} ms, "
            f"max {s['pause_max_ms']:.1f} ms)"
        )


def measure_stalls(seconds: float, clock: Callable[[], float] = time.perf_counter) -> Stalls:
    """Spin on ``clock`` [s] for ``seconds`` and collect every gap longer than PAUSE_S."""
    gaps: list[float] = []
    last = start = clock()
    end = start + seconds
    while last < end:
        now = clock()
        if now - last > PAUSE_S:
            gaps.append((now - last) * 1e3)
        last = now
    return Stalls(last - start, gaps)
