"""Turn indicators as evidence on an agent's modes.

A driver indicates the turn it takes next. A mode whose next turn (the first lane ahead
within ``signal_lookahead`` that turns by more than ``forward_heading``) goes the other way
than the indicator gets its pose likelihood scaled by ``signal_mismatch`` in every cycle,
so the particles move to the modes the indicator announces. Only "left" and "right" are
evidence: "off" is not (many drivers do not indicate), nor are hazard lights or an
indicator perception could not read (None). Nor is an indicator that no mode agrees with
(a lane change, a turn beyond the lookahead): it speaks of something the modes do not hold.
"""

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from giveway.services.prediction.lanes import Hypothesis, LaneGraph

SIDE = {"left": 1, "right": -1}  # signed as heading changes are: left is counter-clockwise


class SignalEvidence:
    """Per hypothesis, the turns along its path (cached); per cycle, each mode's factor."""

    def __init__(self, graph: LaneGraph, turn_angle: float, lookahead: float, mismatch: float) -> None:
        self.graph = graph
        self.turn_angle = turn_angle
        self.lookahead = lookahead
        self.mismatch = mismatch
        self._turns: dict[tuple, tuple[NDArray[np.float64], NDArray[np.int64]]] = {}

    def turns(self, hyp: Hypothesis) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Where each turning lane after the first starts along the path [m], and its side."""
        cached = self._turns.get(hyp.key)
        if cached is None:
            g = self.graph
            lanes = np.array(hyp.lanes, np.int64)
            starts = np.concatenate(([0.0], np.cumsum(g.length[lanes])))[1:-1]
            dyaw = np.array([g.heading_change(int(ln)) for ln in lanes[1:]])
            turning = np.abs(dyaw) > self.turn_angle
            cached = self._turns[hyp.key] = (starts[turning], np.sign(dyaw[turning]).astype(np.int64))
        return cached

    def next_side(self, hyp: Hypothesis, s0: float) -> int:
        """Side of the mode's next turn seen from ``s0`` [m]: +1 left, -1 right, 0 none near."""
        starts, sides = self.turns(hyp)
        k = int(np.searchsorted(starts, s0, side="right"))
        if k < len(starts) and starts[k] - s0 <= self.lookahead:
            return int(sides[k])
        return 0

    def factors(
        self, hyps: Sequence[Sequence[Hypothesis]], s0: NDArray[np.float64], signals: Sequence[int]
    ) -> NDArray[np.float64]:
        """Likelihood factor of every mode (agents' modes one after another, as ``s0``);
        ``signals``: each agent's indicator side (0: no evidence)."""
        out = np.ones(len(s0))
        k = 0
        for modes, side in zip(hyps, signals, strict=True):
            if side:
                # stop modes say nothing about where the agent turns afterwards
                moving = [j for j, h in enumerate(modes) if h.kind != "stop"]
                against = [j for j in moving if self.next_side(modes[j], float(s0[k + j])) != side]
                if len(against) < len(moving):
                    out[[k + j for j in against]] = self.mismatch
            k += len(modes)
        return out
