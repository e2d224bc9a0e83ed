"""The numbers of the section "Wear" (model.md, "Wear: faults that grow"; issue 31): the
same faults abrupt and growing, to ask whether RL degrades more gracefully than MPC when
the system degrades over time (the paper's conclusion).

- per arm (a condition: its controller, who told it the fault, its noise) and ramp: the
  mean maximum imbalance with its interval, over the limit for the same trials, and its
  paired difference from the same faults abrupt;
- per arm, its *degradation slope*: how its maximum imbalance changes per unit of ramp.
  A *unit* is one fault with its abrupt twin (``labels.abrupt_twin``): the k-th trial of
  it at each ramp. Its slope is the least-squares line through them; the arm's is the
  mean over its units with Student's interval (the units are the faults, so the interval
  says how much the slope differs from fault to fault), beside the limit's own slope over
  the same units (what the best any valve sequence can do makes of a slower fault);
- at each noise level and diagnosis source, each learned controller against each MPC
  arm: the difference of their slopes, paired unit by unit (trial k of every condition
  has the same scenario and plant seed, so the slope of the trial-by-trial differences
  is the difference of the slopes), and their paired differences at the shortest and the
  longest ramp;
- per arm and ramp, its prognoses (where a prognoser ran): the alpha-lambda test's passes
  at each lambda and alpha and the mean relative accuracy, of the trial's end and of the
  threshold crossing (``reading`` computes them per trial with ``prognostics``).

Abrupt and growing trials of one fault are different trials (different plant seeds), so
their pairing is by fault alone: with sensor noise, their noise draws differ.
``evaluation`` builds the numbers when some trial's fault grows; ``report.wear`` renders
them.
"""
from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from c130_bringup.analysis.comparisons import Difference, paired
from c130_bringup.analysis.labels import abrupt_twin, growing, ramp_of
from c130_bringup.analysis.limits import Floor, where_of
from c130_bringup.analysis.results import Evaluated, EvaluatedCondition, TrialRecord
from c130_bringup.analysis.scoreboard import NOT_MEASURED, Estimate, predicted_by, told_by
from c130_bringup.analysis.sweeps import first_by
from c130_fuel_sim import metrics, prognostics

#: The controllers that learn (the claim's RL) and those that plan on the model (MPC).
LEARNED = ("online_rl", "offline_rl", "neural_rl")
MODEL_BASED = ("mpc",)
#: The prognoses' tests and accuracies, by their names in ``TrialRecord.prognosis``: of
#: the end, then of the threshold crossing (``crossing_``), each at every lambda.
EVENTS = ("", "crossing_")
PASSES = tuple(f"{event}alpha_lambda_{prognostics.lambda_name(alpha)}{suffix}"
               for event in EVENTS for alpha in prognostics.ALPHAS
               for suffix in ("_l25", "", "_l75"))
ACCURACIES = tuple(f"{event}prognosis_ra{suffix}" for event in EVENTS
                   for suffix in ("_l25", "", "_l75"))
#: A unit: a fault's abrupt twin, and which trial of it (the first, the second, ...).
Unit = tuple[str, int]


@dataclass(frozen=True)
class Passes:
    """How many trials passed a test, of those it could be made on (a prediction came
    before the event)."""

    passed: int
    tried: int


@dataclass(frozen=True)
class AtRamp:
    """An arm's trials at one ramp."""

    ramp: float
    trials: tuple[TrialRecord, ...]
    """Its counted trials."""
    left_out: int
    max_imbalance: Estimate
    limit: float
    """The mean limit over ``trials`` (NaN with none)."""
    ratio: Estimate
    """``max_imbalance`` over ``limit`` (not measured where the limit is 0)."""
    against_abrupt: Difference | None
    """Its maximum imbalance minus the same faults' abrupt, paired unit by unit (None at
    ramp 0, or under two pairs)."""
    passes: dict[str, Passes]
    """By ``PASSES`` name (no key: no prognosis was made)."""
    accuracy: dict[str, Estimate]
    """The mean relative accuracy with its interval, by ``ACCURACIES`` name."""


@dataclass(frozen=True)
class Slope:
    """An arm's degradation slope: change of the maximum imbalance per unit of ramp."""

    mean: float
    low: float
    high: float
    units: int
    limit: float
    """The limit's own slope, the mean over the same units."""


@dataclass
class Arm:
    condition: EvaluatedCondition
    ramps: list[AtRamp]
    slope: Slope | None
    """None where no unit holds two ramps."""
    units: dict[Unit, dict[float, TrialRecord]]
    """Its counted trials by unit and ramp."""


@dataclass(frozen=True)
class Graceful:
    """A learned controller against an MPC arm at one noise level and diagnosis source."""

    learned: Arm
    model_based: Arm
    slopes: Difference | None
    """The learned's slope minus MPC's, paired unit by unit (None under two units)."""
    shortest: tuple[float, Difference | None]
    """(ramp, learned minus MPC there, paired trial by trial) at the shortest ramp."""
    longest: tuple[float, Difference | None]


@dataclass
class WearNumbers:
    ramps: list[float]
    arms: list[Arm]
    comparisons: list[Graceful]
    prognosed: bool
    """Some trial has a prognosis."""


def slope(ramps: Sequence[float], values: Sequence[float]) -> float:
    """The least-squares slope of ``values`` against ``ramps`` (two ramps or more)."""
    x, y = np.asarray(ramps, dtype=float), np.asarray(values, dtype=float)
    x = x - x.mean()
    return float(np.dot(x, y - y.mean()) / np.dot(x, x))


def units(trials: Sequence[TrialRecord]) -> dict[Unit, dict[float, TrialRecord]]:
    """The counted ``trials`` by unit and ramp: the k-th trial (by number, counted or not,
    so a trial left out does not move the others) of each fault at each ramp makes unit
    k of its abrupt twin."""
    seen: Counter[tuple[str, float]] = Counter()
    found: dict[Unit, dict[float, TrialRecord]] = {}
    for t in sorted(trials, key=lambda t: t.trial):
        twin, ramp = abrupt_twin(t.fault), ramp_of(t.fault)
        unit = (twin, seen[(twin, ramp)])
        seen[(twin, ramp)] += 1
        if t.counted:
            found.setdefault(unit, {})[ramp] = t
    return found


def _same(values: Sequence[float]) -> bool:
    return len(set(values)) == 1


def _difference(first: Sequence[float], second: Sequence[float]) -> Difference | None:
    """``first - second`` paired (None under two pairs)."""
    if len(first) < 2:
        return None
    mean, low, high = metrics.paired_difference(first, second)
    return Difference(mean, low, high, (len(first),), _same(first) and _same(second),
                      _same([a - b for a, b in zip(first, second)]))


def _against_abrupt(by_unit: dict[Unit, dict[float, TrialRecord]], ramp: float
                    ) -> Difference | None:
    pairs = [(at[ramp], at[0.0]) for at in by_unit.values() if ramp in at and 0.0 in at]
    return _difference([g.max_imbalance for g, _ in pairs], [a.max_imbalance for _, a in pairs])


def _prognoses(trials: Sequence[TrialRecord]) -> tuple[dict[str, Passes], dict[str, Estimate]]:
    def values(name: str) -> list[float]:
        found = [t.prognosis.get(name, float("nan")) for t in trials]
        return [float(v) for v in found if v == v]
    passes = {name: Passes(int(sum(v)), len(v)) for name in PASSES if (v := values(name))}
    return passes, {name: metrics.mean_ci95(v) for name in ACCURACIES if (v := values(name))}


def _at_ramp(condition: EvaluatedCondition, ramp: float, floor: Floor,
             by_unit: dict[Unit, dict[float, TrialRecord]]) -> AtRamp:
    every = [t for t in condition.trials if ramp_of(t.fault) == ramp]
    counted = tuple(t for t in every if t.counted)
    limit = float(np.mean([floor.of(*where_of(condition, t.fault)).max_imbalance
                           for t in counted])) if counted else float("nan")
    mean = metrics.mean_ci95([t.max_imbalance for t in counted]) if counted else NOT_MEASURED
    ratio = (mean[0] / limit, mean[1] / limit, mean[2] / limit) if limit > 0 \
        else NOT_MEASURED
    passes, accuracy = _prognoses(counted)
    return AtRamp(ramp, counted, len(every) - len(counted), mean, limit, ratio,
                  _against_abrupt(by_unit, ramp) if ramp else None, passes, accuracy)


def _slopes(by_unit: dict[Unit, dict[float, TrialRecord]], condition: EvaluatedCondition,
            floor: Floor) -> Slope | None:
    own, best = [], []
    for at in by_unit.values():
        if len(at) < 2:
            continue
        ramps = sorted(at)
        own.append(slope(ramps, [at[r].max_imbalance for r in ramps]))
        best.append(slope(ramps, [floor.of(*where_of(condition, at[r].fault)).max_imbalance
                                  for r in ramps]))
    if not own:
        return None
    mean, low, high = metrics.mean_ci95(own)
    return Slope(mean, low, high, len(own), float(np.mean(best)))


def _arm(condition: EvaluatedCondition, ramps: list[float], floor: Floor) -> Arm:
    by_unit = units(condition.trials)
    return Arm(condition, [_at_ramp(condition, r, floor, by_unit) for r in ramps],
               _slopes(by_unit, condition, floor), by_unit)


def _same_trial(a: TrialRecord, b: TrialRecord) -> bool:
    return (a.trial, a.seed, a.fault) == (b.trial, b.seed, b.fault)


def graceful(learned: Arm, model_based: Arm, ramps: list[float]) -> Graceful:
    """The learned arm against the MPC arm: their slopes' difference over the units both
    ran on the same trials, at the ramps both counted."""
    mine_slopes, their_slopes = [], []
    for unit, mine in learned.units.items():
        theirs = model_based.units.get(unit, {})
        common = sorted(r for r in mine if r in theirs and _same_trial(mine[r], theirs[r]))
        if len(common) >= 2:
            mine_slopes.append(slope(common, [mine[r].max_imbalance for r in common]))
            their_slopes.append(slope(common, [theirs[r].max_imbalance for r in common]))
    at = {r.ramp: r for r in model_based.ramps}

    def at_ramp(ramp: float) -> tuple[float, Difference | None]:
        mine = next(r for r in learned.ramps if r.ramp == ramp)
        return ramp, paired(mine.trials, at[ramp].trials)
    return Graceful(learned, model_based, _difference(mine_slopes, their_slopes),
                    at_ramp(ramps[0]), at_ramp(ramps[-1]))


def _key(condition: EvaluatedCondition) -> tuple[str, float, str]:
    return condition.noise_mode, condition.noise, told_by(condition)


def wear(pairs: Sequence[Evaluated], floor: Floor) -> WearNumbers | None:
    """The section's numbers, or None when no trial's fault grows. A condition the
    campaign repeats (the same controller, diagnosis, prognoser and noise) is one arm."""
    trials = [t for c, _ in pairs for t in c.trials]
    if not any(growing(t.fault) for t in trials):
        return None
    ramps = sorted({ramp_of(t.fault) for t in trials})
    chosen = first_by(pairs, lambda c: (c.label, told_by(c), predicted_by(c), c.noise_mode,
                                        c.noise))
    arms = [_arm(c, ramps, floor) for c, _ in chosen.values()]
    comparisons = [graceful(a, b, ramps) for a in arms for b in arms
                   if a.condition.controller in LEARNED
                   and b.condition.controller in MODEL_BASED
                   and _key(a.condition) == _key(b.condition)]
    return WearNumbers(ramps, arms, comparisons,
                       any(t.prognosis for a in arms for r in a.ramps for t in r.trials))
