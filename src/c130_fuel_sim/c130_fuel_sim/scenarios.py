"""Which tank leaks in each trial: the fault injector's draws, with no ROS in them, so a
trial in-process faces the fault the graph's trial with the same seeds faced."""
from __future__ import annotations

import numpy as np

from . import fuel_system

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


TRUE_DIAGNOSIS = -1
#: ``diagnosed_fault`` for a diagnoser that confuses each tank with its neighbour in the
#: tank order (T1 and T2, TLA and TRA, T3 and T4: the pairs whose sensors and plumbing
#: sit side by side); no leak is still diagnosed as none.
NEIGHBOUR_DIAGNOSIS = -2
NEIGHBOUR = {0: 0, 1: 2, 2: 1, 3: 4, 4: 3, 5: 6, 6: 5}


def diagnosed(leak: fuel_system.Leak, diagnosed_fault: int = TRUE_DIAGNOSIS) -> fuel_system.Leak:
    """What the diagnoser tells the controllers: the true leak (``diagnosed_fault`` -1), its
    neighbour's (-2), or the fixed tank 0-6, with the true leak constant and onset."""
    if diagnosed_fault == TRUE_DIAGNOSIS:
        return leak
    told = NEIGHBOUR[leak.fault] if diagnosed_fault == NEIGHBOUR_DIAGNOSIS else diagnosed_fault
    return fuel_system.Leak(told, leak.leak_constant, leak.onset_step)
