"""The numbers of the section "Beyond the paper": each arm (by its label: a controller,
with the state estimator or not) against sensor noise and the limit, under process noise,
with a late or wrong diagnosis from the oracle, what each decision cost, and the paper's
question answered by paired differences at the highest noise.

``report.beyond`` renders them; ``evaluation`` computes them when a campaign has
conditions beyond the paper's setting or the learning controller, told by the oracle
(those told by a diagnoser or nobody are the diagnosis section's), and they make a table.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from c130_bringup.analysis.comparisons import Comparison, paired
from c130_bringup.analysis.labels import controller_label
from c130_bringup.analysis.limits import Floor
from c130_bringup.analysis.results import Evaluated, EvaluatedCondition, Summary
from c130_bringup.analysis.sweeps import Points, Sweep, against_limit, by_arm, first_by
from c130_bringup.experiment.conditions import Diagnosis

#: The arms the paper's question is answered with, by label.
MPC = controller_label("mpc")
NEURAL_RL = controller_label("neural_rl")
MPC_ESTIMATOR = MPC + " + estimator"


@dataclass(frozen=True)
class Growth:
    """One arm's (by label) mean maximum imbalance at the lowest and the highest noise."""

    arm: str
    at_low: float
    at_high: float
    growth: float
    """at_high / at_low (NaN where at_low is 0)."""
    to_limit: float
    """at_high over the limit at the highest noise."""


@dataclass
class Answer:
    """Which is more robust to noise, model-based or learning-based control: the arms'
    growth, and the comparisons that decide the words, each at the highest noise."""

    low: float
    high: float
    limit: float
    """The limit at the highest noise."""
    growth: list[Growth]
    """Lowest mean at the highest noise first."""
    runner_up: Comparison | None
    """The lowest arm against the next."""
    learner: Comparison | None
    """neural RL against MPC, both on raw measurements."""
    estimator: Comparison | None
    """MPC with the estimator against MPC on raw measurements."""
    estimator_to_best: Comparison | None
    """MPC with the estimator against the lowest arm, when that is another."""


@dataclass
class LateDiagnosis:
    """Mean maximum imbalance per arm (by label) and sigma with a late or wrong diagnosis
    from the oracle, beside the timely, correct one at the same sigma."""

    arms: list[tuple[str, float]]
    """(label, sigma) of each row."""
    columns: list[tuple[int, int | str]]
    """(detection delay, diagnosed fault) of each column."""
    late: dict[tuple[str, float, int, int | str], Summary]
    timely: dict[tuple[str, float], Summary]


@dataclass
class BeyondNumbers:
    """The numbers of the section "Beyond the paper"."""

    sensor: Sweep | None
    """Arms under sensor noise (more than one sigma), against the limit."""
    process: Points
    late: LateDiagnosis | None
    costs: list[tuple[str, Summary]]
    """Each arm's summary at its lowest sensor noise."""
    answer: Answer | None
    estimator: bool
    """An arm has the state estimator."""
    learner: bool
    """neural RL is an arm."""


def _oracle(pairs: list[Evaluated]) -> list[Evaluated]:
    """The conditions the fault injector told (the diagnosis section's are the others)."""
    return [p for p in pairs if p[0].diagnosis is Diagnosis.ORACLE]


def _late_diagnosis(pairs: list[Evaluated]) -> LateDiagnosis | None:
    late = [p for p in _oracle(pairs) if p[0].told]
    if not late:
        return None
    timely = {(c.label, c.noise): r for c, r in first_by(
        [p for p in pairs if not p[0].told], lambda c: (c.label, c.noise)).values()}
    return LateDiagnosis(sorted({(c.label, c.noise) for c, _ in late}),
                         sorted({(c.detection_delay, c.diagnosed_fault) for c, _ in late},
                                key=str),
                         {(c.label, c.noise, c.detection_delay, c.diagnosed_fault): r
                          for c, r in late}, timely)


def _compare(first: EvaluatedCondition, second: EvaluatedCondition, subject: str,
             ) -> Comparison:
    return Comparison(subject, first.label, second.label, paired(first, second))


def answer(sweep: Sweep, floor: Floor) -> Answer | None:
    """The paper's question answered from a sensor-noise sweep by arm; None under two
    noise levels or with no arm at both ends."""
    sigmas = sweep.values
    if len(sigmas) < 2:
        return None
    low, high = sigmas[0], sigmas[-1]
    both = {k: (v[low][1]["max_imbalance_mean"], v[high][1]["max_imbalance_mean"])
            for k, v in sweep.points.items() if low in v and high in v}
    if not both:
        return None
    at_high = {k: sweep.points[k][high][0] for k in both}
    limit = float(np.mean([floor(c)["max_imbalance"] for v in sweep.points.values()
                           for x, (c, _) in v.items() if x == high]))
    ranked = sorted(both, key=lambda k: both[k][1])
    growth = [Growth(k, a, b, b / a if a > 0 else float("nan"), b / limit)
              for k, (a, b) in sorted(both.items(), key=lambda item: item[1][1])]
    best = ranked[0]
    return Answer(
        low, high, limit, growth,
        _compare(at_high[best], at_high[ranked[1]], "the lowest against the next")
        if len(ranked) > 1 else None,
        _compare(at_high[NEURAL_RL], at_high[MPC], "learning against model-based, on raw "
                 "measurements") if {NEURAL_RL, MPC} <= set(both) else None,
        _compare(at_high[MPC_ESTIMATOR], at_high[MPC], "what the estimator gives MPC")
        if {MPC_ESTIMATOR, MPC} <= set(both) else None,
        _compare(at_high[MPC_ESTIMATOR], at_high[best], "the estimator against the lowest")
        if MPC_ESTIMATOR in both and best != MPC_ESTIMATOR else None)


def beyond(pairs: list[Evaluated], floor: Floor) -> BeyondNumbers | None:
    """The section's numbers, or None when no condition the oracle told goes beyond the
    paper (an estimator, a late or wrong diagnosis, neural RL), or none makes a table
    (a sensor-noise sweep, process noise, a late or wrong diagnosis)."""
    told = _oracle(pairs)
    if not any(c.estimator != "none" or c.told or c.controller == "neural_rl"
               for c, _ in told):
        return None
    points = {k: v for k, v in by_arm(told, "sensor").items() if len(v) > 1}
    sensor = against_limit(points, floor) if points else None
    process, late = by_arm(told, "process"), _late_diagnosis(told)
    if not (sensor or process or late):
        return None
    tabled = [c for series in [*points.values(), *process.values()] for c, _ in series.values()]
    tabled += [c for c, _ in told if late and c.told]
    return BeyondNumbers(sensor, process, late,
                  [(label, series[min(series)][1]) for label, series in points.items()],
                  answer(sensor, floor) if sensor else None,
                  any(c.estimator != "none" for c in tabled),
                  any(c.controller == "neural_rl" for c in tabled))
