"""Differences between two sets of trials with their 95% intervals, and the verdict the
interval allows: what every comparison the report puts in words rests on.

Paired where both sides ran the same trials (a campaign's trial k of every condition has
the same scenario and plant seed: common random numbers), Welch's otherwise. A
difference also says whether its trials varied at all: at sigma 0 trials of one scenario
are often identical, and a zero-width interval then says nothing was random, not that
something was measured to be exact. Of ``analysis`` it imports only ``results``.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from c130_bringup.analysis.results import EvaluatedCondition, TrialRecord
from c130_fuel_sim import metrics
from c130_fuel_sim.ties import TOLERANCE

Trials = EvaluatedCondition | Sequence[TrialRecord]


@dataclass(frozen=True)
class Difference:
    """``first - second`` in one metric: the difference of the means and its 95%
    interval."""

    mean: float
    low: float
    high: float
    trials: tuple[int, ...]
    """(pairs,) for a paired difference, (first's, second's) for an unpaired one."""
    identical: bool
    """Every trial on each side gave the same value: the interval has no width because
    nothing varied."""
    constant: bool
    """Every paired difference is the same (implied by ``identical``): the interval has
    no width."""

    @property
    def paired(self) -> bool:
        return len(self.trials) == 1

    @property
    def verdict(self) -> str:
        """'lower' or 'higher' where the interval excludes 0, '' where it holds it (no
        difference is found) or there is none. A bound within the tie rule's tolerance
        of 0 holds it: a fault-free trial ending 5.7e-14 out of balance is a rounding, not
        a worse controller."""
        return "lower" if self.high < -TOLERANCE else "higher" if self.low > TOLERANCE else ""


def _counted(trials: Trials) -> list[TrialRecord]:
    return trials.counted() if isinstance(trials, EvaluatedCondition) else list(trials)


def _same(values: Sequence[float]) -> bool:
    return len(set(values)) == 1


def paired(first: Trials, second: Trials, metric: str = "max_imbalance") -> Difference | None:
    """``first - second`` in ``metric``, paired trial by trial: over the trials both count
    that ran the same scenario with the same plant seed. None under two such pairs."""
    theirs = {t.trial: t for t in _counted(second) if t.counted}
    matched = [(t, theirs[t.trial]) for t in _counted(first) if t.counted and t.trial in theirs
               and (theirs[t.trial].seed, theirs[t.trial].fault) == (t.seed, t.fault)]
    if len(matched) < 2:
        return None
    a = [getattr(t, metric) for t, _ in matched]
    b = [getattr(t, metric) for _, t in matched]
    mean, low, high = metrics.paired_difference(a, b)
    return Difference(mean, low, high, (len(matched),), _same(a) and _same(b),
                      _same([x - y for x, y in zip(a, b)]))


def unpaired(first: Sequence[TrialRecord], second: Sequence[TrialRecord],
             metric: str = "max_imbalance") -> Difference:
    """``mean(first) - mean(second)`` in ``metric`` over different trials, with Welch's
    interval (NaN bounds when a side has fewer than two trials)."""
    a = [getattr(t, metric) for t in first]
    b = [getattr(t, metric) for t in second]
    mean, low, high = metrics.unpaired_difference(a, b)
    identical = len(a) > 1 and len(b) > 1 and _same(a) and _same(b)
    return Difference(mean, low, high, (len(a), len(b)), identical, identical)


@dataclass(frozen=True)
class Comparison:
    """One row of a findings table: on ``subject``, ``first`` minus ``second``."""

    subject: str
    first: str
    second: str
    difference: Difference | None
    """None where fewer than two trials pair."""
