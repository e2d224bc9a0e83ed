"""The numbers of the paper's sections: the noise sweep (its Figure 1) against the limit,
the density sweep (Figure 2), the combined case (Table 3) beside the published values, a
representative trial per controller and the policy each really ran.

``report.paper`` renders them; ``evaluation`` computes them for every campaign.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from c130_bringup.analysis.limits import Floor
from c130_bringup.analysis.results import Evaluated, EvaluatedCondition, TrialRecord
from c130_bringup.analysis.sweeps import (
    Sweep,
    against_limit,
    density_sweep,
    first_by,
    noise_sweep,
)
from c130_fuel_sim import model

#: Published Table 3 (sigma = 0.05, rho = 0.5): (maximum, total imbalance).
PAPER_TABLE_3 = {"mpc": (147.66, 1972.89), "online_rl": (75.17, 721.57)}


@dataclass(frozen=True)
class Policy:
    """What one arm (``EvaluatedCondition.arm_label``: MPC of each horizon apart, with the
    estimator apart) chose, over every counted trial of every condition it ran."""

    applied: bool
    """Read from the commands the plant applied (a node of the user's, which reports no
    decisions), not from its decisions."""
    decisions: int
    distinct: int
    """How many valve configurations it chose at all."""
    shares: tuple[float, ...]
    """The share of its decisions of each of the 64 valve configurations."""
    most_chosen: tuple[tuple[str, float], ...]
    """Its three commonest configurations (V1 V2 VLA VRA V3 V4, 1 = open) and their
    shares."""


@dataclass
class PaperNumbers:
    """The numbers of the paper's sections."""

    noise: Sweep | None
    """Table-1 conditions under sensor noise, against the limit."""
    density: Sweep | None
    combined: list[tuple[Evaluated, tuple[float, float] | None]]
    """The combined case's conditions (sigma 0.05, rho 0.5), each with the paper's
    (maximum, total) if it published its controller's."""
    elsewhere: dict[str, list[float]]
    """The controllers of the paper's Table 3 that ran at sigma 0.05 in the paper's
    setting but not at rho 0.5 (so not in the combined case), with the densities they
    ran at."""
    lowest: float | None
    """The lowest sensor noise of the Table-1 conditions: the representative trials'."""
    representative: dict[str, TrialRecord]
    """Per controller at the lowest noise, the leak trial nearest its median maximum
    imbalance."""
    policies: dict[str, Policy]
    """By arm, in the order of the controllers."""


def _representative(condition: EvaluatedCondition) -> TrialRecord | None:
    """The counted trial whose maximum imbalance is nearest the condition's median."""
    counted = [t for t in condition.counted() if t.fault != "none"]
    if not counted:
        return None
    median = np.median([t.max_imbalance for t in counted])
    return min(counted, key=lambda t: (abs(t.max_imbalance - median), t.trial))


def _bits(action: int) -> str:
    return "".join(str(int(v)) for v in model.ACTIONS[action])


def _policies(pairs: list[Evaluated]) -> dict[str, Policy]:
    counts: dict[str, Counter[int]] = {}
    applied: dict[str, bool] = {}
    for condition, _ in sorted(pairs, key=lambda p: (p[0].controller, p[0].arm_label)):
        counts.setdefault(condition.arm_label, Counter()).update(
            int(a) for t in condition.counted() for a in t.actions)
        applied[condition.arm_label] = condition.external
    policies = {}
    for arm, counter in counts.items():
        total = sum(counter.values())
        shares = tuple(counter.get(a, 0) / (total or 1) for a in range(len(model.ACTIONS)))
        policies[arm] = Policy(applied[arm], total, len(counter), shares, tuple(
            (_bits(a), n / total) for a, n in counter.most_common(3)))
    return policies


def paper(pairs: list[Evaluated], papers_faults: list[Evaluated], floor: Floor) -> PaperNumbers:
    """The paper's sections: the sweeps and the combined case from ``papers_faults`` (the
    conditions whose every trial ran one of the paper's faults), the representative
    trials and policies from every condition."""
    noise, density = noise_sweep(papers_faults), density_sweep(papers_faults)
    table_3 = [(c, r) for c, r in papers_faults if c.noise == 0.05 and c.paper_setting
               and set(c.changed()) <= {"density"}]
    combined = sorted(first_by(
        [(c, r) for c, r in table_3 if c.density == 0.5 or c.controller == "all_open"],
        lambda c: (c.controller, c.noise_mode)).values(),
        key=lambda p: (p[0].noise_mode, p[0].controller))
    in_table = {c.controller for c, _ in combined}
    elsewhere: dict[str, list[float]] = {}
    for c, _ in table_3:
        if c.controller in PAPER_TABLE_3 and c.controller not in in_table:
            elsewhere.setdefault(c.arm_label, []).append(c.density)
    table_1 = [p for p in pairs if p[0].noise_mode == "sensor" and p[0].family() == "table1"]
    lowest = min((c.noise for c, _ in table_1), default=None)
    baseline = {c.label: c for c, _ in first_by(
        sorted([p for p in table_1 if p[0].noise == lowest], key=lambda p: p[0].controller),
        lambda c: c.label).values()}
    return PaperNumbers(against_limit(noise, floor) if noise else None,
                 Sweep(density) if density else None,
                 [(pair, PAPER_TABLE_3.get(pair[0].controller)) for pair in combined],
                 {arm: sorted(set(found)) for arm, found in elsewhere.items()}, lowest,
                 {label: t for label, c in baseline.items() if (t := _representative(c))},
                 _policies(pairs))
