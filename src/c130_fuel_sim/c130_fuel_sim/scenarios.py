"""Which tank leaks in each trial: the fault injector's draws, with no ROS in them, so a
trial in-process faces the fault the graph's trial with the same seeds faced."""
from __future__ import annotations

import numpy as np

from . import model

DRAWS = ("fixed", "random", "sequential")


class FaultDraw:
    """fixed: always ``fault``; random: drawn from ``faults`` with ``seed``; sequential:
    ``faults`` in order, cycling. The injector draws once at start-up (the first trial's
    scenario) and once for every later trial."""

    def __init__(self, draw: str = "fixed", fault: int = 0, faults=(0,), seed: int = 0):
        if draw not in DRAWS:
            raise ValueError(f"draw must be one of {DRAWS}, not {draw!r}")
        self.draw, self.fault, self.faults = draw, int(fault), [int(f) for f in faults]
        self.rng = np.random.default_rng(seed)
        self.draws = 0

    def next(self) -> int:
        self.draws += 1
        if self.draw == "random":
            return int(self.rng.choice(self.faults))
        if self.draw == "sequential":
            return self.faults[(self.draws - 1) % len(self.faults)]
        return self.fault


def diagnosed(leak: model.Leak, diagnosed_fault: int = -1) -> model.Leak:
    """What the diagnoser tells the controllers: the true leak (``diagnosed_fault`` -1), or
    another tank with the same leak constant, as a diagnoser that confuses tanks would."""
    if diagnosed_fault < 0:
        return leak
    return model.Leak(diagnosed_fault, leak.leak_constant, leak.onset_step)
