"""The numbers of the section "Time and compute": the paper's conclusion asked again
(which controller wins under which budget of time and compute), from the conditions whose
time is not the paper's (model.md, "Time").

- a sweep per time knob (the control period, the command delay, the evaluation budget,
  the compute scale): each arm's mean against the knob, beside the limit at that period;
- at each value of each knob, the lowest arm against the next, a paired difference, over
  all the trials and per fault class;
- score against compute per decision, with each controller's Pareto front;
- realtime: how late each controller's commands applied, as the plant measured it.

``report.in_time`` renders them; ``evaluation`` computes them when some condition's time
is not the paper's.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np

from c130_bringup.analysis.comparisons import Comparison, paired
from c130_bringup.analysis.labels import fault_class
from c130_bringup.analysis.limits import Floor
from c130_bringup.analysis.results import (
    SETTING_NAMES,
    Evaluated,
    EvaluatedCondition,
    TrialRecord,
)
from c130_bringup.analysis.sweeps import Points, Sweep, against_limit, first_by
from c130_fuel_sim import metrics

#: The knobs of time and compute, in the order the section gives them.
KNOBS = ("control_period", "command_delay", "evaluation_budget", "compute_scale")
#: How the report names each knob.
KNOB_WORDS = {"control_period": "control period (s)", "command_delay": "command delay (s)",
              "evaluation_budget": "evaluation budget (model evaluations a decision)",
              "compute_scale": "compute scale (simulated s per wall s of decision)"}
#: The knobs a condition's time is off the paper's in, with realtime.
TIMED = (*KNOBS, "rate")


def knob_value(condition: EvaluatedCondition, knob: str) -> float:
    """A condition's value of ``knob``; an evaluation budget of none (0) is infinite."""
    if knob == "evaluation_budget":
        budget = float(condition.changed().get("evaluation_budget", 0) or 0)
        return budget or math.inf
    return float(getattr(condition, knob))


def timed(condition: EvaluatedCondition) -> bool:
    """Its time or compute is not the paper's: another control period than its step, a
    command delay, charged compute, an evaluation budget, or realtime."""
    return any(name in condition.changed() for name in TIMED)


def _arm(condition: EvaluatedCondition, knob: str, shared: tuple[str, ...] = ()) -> str:
    """What a sweep over ``knob`` holds fixed, as the report names it: the condition's
    label and diagnosis but for ``knob`` and the settings ``shared`` by every condition of
    the section, with its noise where there is some."""
    words = [condition.label_apart(knob, *shared), condition.told]
    words.append(f"sigma={condition.noise:g}" if condition.noise else "")
    return ", ".join(filter(None, words))


@dataclass(frozen=True)
class Winner:
    """At one value of a knob, over one set of trials: the lowest arm's mean maximum
    imbalance against the next."""

    value: float
    trials: str
    """'all' or the fault class the comparison is over."""
    best: str
    best_mean: float
    comparison: Comparison | None
    """The lowest against the next (None where only one arm ran)."""


@dataclass
class TimeSweep:
    knob: str
    sweep: Sweep
    """Every arm's conditions by the knob's value, against the limit at each."""
    winners: list[Winner]


@dataclass(frozen=True)
class ComputePoint:
    """One condition in the figure of score against compute."""

    controller: str
    label: str
    evaluations: float
    """Mean model evaluations a decision."""
    decision_ms: float
    score: float | None
    """Mean maximum imbalance over the limit for the same trials (None: the limit is 0)."""
    front: bool
    """On its controller's Pareto front: no other of its points is as cheap and better."""


@dataclass(frozen=True)
class Lateness:
    """A realtime condition: when its commands applied, as the plant measured it."""

    label: str
    rate: float
    period: float
    trials: int
    delay: tuple[float, float, float]
    """The mean of the trials' mean applied delay (s), with its 95% interval."""
    worst: float
    """The longest any command of any trial waited (s)."""
    missed: float
    """Missed deadlines a trial (measurements the next one came before a command for)."""
    decision_ms: float


@dataclass
class TimeNumbers:
    sweeps: list[TimeSweep]
    compute: list[ComputePoint]
    compute_at: tuple[float, float]
    """(plant_dt, control period) of the conditions the compute figure compares."""
    realtime: list[Lateness]
    shared: str = ""
    """The settings every timed condition has off the paper's (``dt=0.25``), which the
    arms' labels leave out."""


def _shared(pairs: list[Evaluated]) -> dict[str, Any]:
    """The settings off their defaults that every timed condition has, at one value: the
    knobs apart (a knob every condition has at one value is no sweep, and stays in)."""
    settings = [c.changed() for c, _ in pairs if timed(c)]
    common = dict(settings[0]) if settings else {}
    for changed in settings[1:]:
        common = {k: v for k, v in common.items() if k in changed and changed[k] == v}
    return {k: v for k, v in common.items() if k not in TIMED and k != "horizon"}


def _sweep_points(pairs: list[Evaluated], knob: str, shared: tuple[str, ...] = ()) -> Points:
    """By arm (everything but the knob: another knob off the paper's makes another arm),
    its conditions by the knob's value; only arms with more than one value."""
    points: Points = {}
    chosen = first_by(pairs, lambda c: (_arm(c, knob, shared), knob_value(c, knob)))
    for (arm, value), pair in sorted(chosen.items(), key=lambda item: (
            item[1][0].controller, item[0][0], item[0][1])):
        points.setdefault(arm, {})[value] = pair
    return {arm: series for arm, series in points.items() if len(series) > 1}


def _winners(sweep: Sweep) -> list[Winner]:
    found = []
    for value in sweep.values:
        at = {arm: series[value][0] for arm, series in sweep.points.items() if value in series}
        classes = sorted({fault_class(t.fault) for c in at.values() for t in c.counted()})
        for subset in ["all", *classes] if len(classes) > 1 else ["all"]:
            def trials(c: EvaluatedCondition, subset: str = subset) -> list[TrialRecord]:
                return [t for t in c.counted() if subset == "all" or fault_class(t.fault) == subset]
            means = {arm: float(np.mean([t.max_imbalance for t in trials(c)]))
                     for arm, c in at.items() if trials(c)}
            if not means:
                continue
            ranked = sorted(means, key=means.__getitem__)
            comparison = Comparison("the lowest against the next", ranked[0], ranked[1],
                                    paired(trials(at[ranked[0]]), trials(at[ranked[1]]))) \
                if len(ranked) > 1 else None
            found.append(Winner(value, subset, ranked[0], means[ranked[0]], comparison))
    return found


def _compute(pairs: list[Evaluated], floor: Floor) -> tuple[list[ComputePoint], tuple]:
    """Score against compute at the campaign's most common period, for the lockstep
    conditions that charge no compute and delay no command (there, compute buys search
    and costs nothing else)."""
    free = [p for p in pairs if not p[0].rate and not p[0].command_delay
            and not p[0].compute_scale and p[1]["trials"]
            and p[1]["evaluations_per_step"] == p[1]["evaluations_per_step"]]
    if not free:
        return [], (float("nan"), float("nan"))
    at = Counter((c.dt, c.control_period) for c, _ in free).most_common(1)[0][0]
    points = []
    for condition, row in free:
        if (condition.dt, condition.control_period) != at:
            continue
        limit = floor(condition)["max_imbalance"]
        points.append((condition, row, row["max_imbalance_mean"] / limit if limit > 0 else None))
    found = []
    for condition, row, score in points:
        rivals = [(r["evaluations_per_step"], s) for c, r, s in points
                  if c.controller == condition.controller and s is not None and c is not condition]
        front = score is not None and not any(
            cost <= row["evaluations_per_step"] and other < score for cost, other in rivals)
        found.append(ComputePoint(condition.controller, condition.full_label,
                                  row["evaluations_per_step"], row["mean_decision_ms"], score,
                                  front))
    return found, at


#: The one reason to leave a trial out that a realtime table keeps it for: on the wall
#: clock, a missed deadline is what is measured, not a trial that went wrong.
LATE_ONLY = "missed deadlines"


def _realtime(pairs: list[Evaluated]) -> list[Lateness]:
    """Each realtime condition's delays over its trials that completed whole, those that
    missed deadlines included."""
    found = []
    for condition, row in pairs:
        counted = [t for t in condition.trials if t.excluded in ("", LATE_ONLY)
                   and t.mean_applied_delay == t.mean_applied_delay]
        if not condition.rate or not counted:
            continue
        found.append(Lateness(
            condition.full_label, condition.rate, condition.control_period, len(counted),
            metrics.mean_ci95([t.mean_applied_delay for t in counted]),
            max(t.max_applied_delay for t in counted),
            float(np.mean([t.missed_deadlines for t in counted])), row["mean_decision_ms"]))
    return found


def in_time(pairs: list[Evaluated], floor: Floor) -> TimeNumbers | None:
    """The section's numbers, or None when every condition's time is the paper's."""
    if not any(timed(c) for c, _ in pairs):
        return None
    shared = _shared(pairs)
    sweeps = []
    for knob in KNOBS:
        points = _sweep_points(pairs, knob, tuple(shared))
        if points:
            sweep = against_limit(points, floor)
            sweeps.append(TimeSweep(knob, sweep, _winners(sweep)))
    compute, at = _compute(pairs, floor)
    words = ", ".join(f"{SETTING_NAMES.get(k, k)}={v:g}" if isinstance(v, float)
                      else f"{SETTING_NAMES.get(k, k)}={v}" for k, v in shared.items())
    return TimeNumbers(sweeps, compute, at, _realtime(pairs), words)
