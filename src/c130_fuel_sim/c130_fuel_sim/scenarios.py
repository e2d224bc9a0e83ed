"""Which scenario each trial faces and what the controllers are told of it: the fault
injector's draws and diagnoses, with no ROS in them, so a trial in-process faces the
scenario the graph's trial with the same seeds faced, and is told the same."""
from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from . import faults

DRAWS = ("fixed", "random", "sequential")


class FaultDraw:
    """fixed: always ``fault``; random: drawn from ``faults`` with ``seed``; sequential:
    ``faults`` in order, cycling. The injector draws once at start-up (the first trial's
    scenario) and once for every later trial. Faults are anything ``faults.parse`` takes
    (a scenario string, a paper fault number); each draw returns it as given."""

    def __init__(self, draw: str = "fixed", fault: faults.Scenario | str | int | np.integer = 0,
                 faults: Iterable[faults.Scenario | str | int | np.integer] = (0,),
                 seed: int = 0) -> None:
        if draw not in DRAWS:
            raise ValueError(f"draw must be one of {DRAWS}, not {draw!r}")
        self.draw, self.fault, self.faults = draw, fault, list(faults)
        self.rng = np.random.default_rng(seed)
        self.draws = 0

    def next(self) -> faults.Scenario | str | int | np.integer:
        self.draws += 1
        if self.draw == "random":
            # an index, drawn as choice(faults) would draw it, whatever the faults' types
            return self.faults[int(self.rng.choice(len(self.faults)))]
        if self.draw == "sequential":
            return self.faults[(self.draws - 1) % len(self.faults)]
        return self.fault


#: ``diagnosed_fault`` values with a meaning of their own; any other value is a scenario.
TRUE_DIAGNOSIS = -1
#: Every fault blamed on the neighbouring component (T1 and T2, TLA and TRA, T3 and T4,
#: and the valves alike: the pairs whose sensors and plumbing sit side by side).
NEIGHBOUR_DIAGNOSIS = -2
#: The true kinds and components with their default magnitudes.
NOMINAL_DIAGNOSIS = "nominal"
DIAGNOSIS_WORDS: dict[str, int | str] = {"truth": TRUE_DIAGNOSIS,
                                         "neighbour": NEIGHBOUR_DIAGNOSIS,
                                         NOMINAL_DIAGNOSIS: NOMINAL_DIAGNOSIS}


def diagnosis_rule(value: faults.Scenario | str | int | np.integer) -> int | str:
    """``diagnosed_fault`` in its one spelling: -1, -2, ``nominal``, or a canonical
    scenario string (a paper number 0-6 stays a number). FaultError for anything else."""
    if isinstance(value, str) and value.strip() in DIAGNOSIS_WORDS:
        return DIAGNOSIS_WORDS[value.strip()]
    if isinstance(value, str) and value.strip().lstrip("-").isdigit():
        value = int(value)
    if value in (TRUE_DIAGNOSIS, NEIGHBOUR_DIAGNOSIS) and not isinstance(value, bool):
        return TRUE_DIAGNOSIS if value == TRUE_DIAGNOSIS else NEIGHBOUR_DIAGNOSIS
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        faults.parse(value)  # 0-6, or the error saying so
        return int(value)
    return faults.canonical(value)


def diagnosed(truth: faults.Scenario,
              diagnosed_fault: faults.Scenario | str | int | np.integer = TRUE_DIAGNOSIS,
              ) -> faults.Scenario:
    """What the diagnosis tells the controllers of ``truth``: the truth itself (-1), its
    neighbour's (-2), its ``nominal`` twin, or a fixed scenario, which applies from the
    truth's first onset unless it sets onsets of its own.

    A paper number (0-6) names only a tank, so it takes the truth's leak constant. A
    written-out scenario is told as written: ``leak T3`` and ``leak T2 F=8`` are F = 8
    whatever the truth's F (the canonical spelling drops a default F, so the two read
    alike here, and neither may inherit)."""
    rule = diagnosis_rule(diagnosed_fault)
    if rule == TRUE_DIAGNOSIS:
        return truth
    if rule == NEIGHBOUR_DIAGNOSIS:
        return truth.neighbour()
    if rule == NOMINAL_DIAGNOSIS:
        return truth.nominal()
    leak = truth.leak if isinstance(rule, int) else None
    told = faults.parse(rule, leak.value if leak else faults.DEFAULT_LEAK_CONSTANT)
    return told.starting_at(truth.onset)
