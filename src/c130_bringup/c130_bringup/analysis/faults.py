"""The numbers of the section "Faults beyond leaks": per fault class and arm, the means of
both imbalances and the stranded fuel against the limit for the same trials; what a
wrong magnitude and a faulty sensor cost; and the findings, each a difference with its
interval.

``report.faults`` renders them; ``evaluation`` computes them for a campaign with faults
beyond the paper's.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from c130_bringup.analysis.comparisons import Comparison, Difference, paired, unpaired
from c130_bringup.analysis.labels import controller_label, fault_class, sensor_twin
from c130_bringup.analysis.limits import Floor, where_of
from c130_bringup.analysis.results import Evaluated, EvaluatedCondition, TrialRecord
from c130_bringup.experiment.conditions import Diagnosis

#: Within this factor of the limit, a mean is said to be at it.
AT_LIMIT = 1.05
#: (sigma, diagnosed fault: -1 the truth or ``nominal``, the arm's label).
CellKey = tuple[float, int | str, str]


@dataclass(frozen=True)
class ClassCell:
    """One arm on one fault class: the means over its counted trials and the limit for
    those trials (NaN where none is counted)."""

    max_imbalance: float
    total_imbalance: float
    stranded_fuel: float
    limit_max: float
    limit_total: float
    counted: tuple[TrialRecord, ...]
    refused: int
    """Its trials the controller refused."""

    @property
    def max_ratio(self) -> float | None:
        """The mean maximum imbalance over the limit (None where the limit is 0)."""
        return self.max_imbalance / self.limit_max if self.limit_max > 0 else None

    @property
    def total_ratio(self) -> float | None:
        return self.total_imbalance / self.limit_total if self.limit_total > 0 else None


@dataclass
class Findings:
    """What the tables say, at the lowest noise, told the truth."""

    sigma: float
    short: list[tuple[float, str]]
    """(ratio, class): the tank and valve faults on which N = 1 MPC is more than
    ``AT_LIMIT`` above the limit, the farthest first."""
    at_limit: list[str]
    """The tank and valve faults on which it is within ``AT_LIMIT`` of it."""
    lowest: tuple[str, ClassCell] | None
    """The arm with the lowest mean on the farthest class, and its cell."""
    comparisons: list[Comparison]
    misled: list[str]
    """The arms a faulty sensor costs: higher on some sensor class than without it."""
    unmoved: list[str]
    """The arms compared on a sensor class and higher on none."""


@dataclass
class FaultNumbers:
    """The numbers of the section "Faults beyond leaks"."""

    cells: dict[CellKey, dict[str, ClassCell]]
    classes: list[str]
    """The fault classes, in the order the campaign first ran them: the tables' rows."""
    arms: list[str]
    """The arms by label (its first word, then the whole): the tables' columns."""
    sigmas: list[float]
    sizes: dict[float, list[int]]
    """Per sigma, the trials per class (counted or refused), each size once."""
    inexact: list[str]
    """The scenarios whose limit is a beam's best, not exact."""
    sized: list[str]
    """Classes with a magnitude, where a wrong one can be told."""
    told_nominal: list[str]
    """Arms run with the nominal diagnosis too."""
    sensed: dict[str, str]
    """Classes with a sensor fault whose twin without it is in the campaign, and the twin."""
    findings: Findings
    learner: list[Comparison]
    """neural RL against N = 1 MPC on each class, at each sigma, told the truth (paired):
    where the learner trained on every class beats the model-based controller."""


def _cell(trials: list[TrialRecord], floor: Floor, condition: EvaluatedCondition) -> ClassCell:
    counted = [t for t in trials if t.counted]
    found = floor(condition, counted) if counted else {}
    means = {metric: float(np.mean([getattr(t, metric) for t in counted])) if counted
             else float("nan") for metric in ("max_imbalance", "total_imbalance", "stranded_fuel")}
    return ClassCell(means["max_imbalance"], means["total_imbalance"], means["stranded_fuel"],
                     found.get("max_imbalance", float("nan")),
                     found.get("total_imbalance", float("nan")), tuple(counted),
                     sum(t.excluded.startswith("controller refused") for t in trials))


def class_cells(pairs: list[Evaluated], floor: Floor) -> dict[CellKey, dict[str, ClassCell]]:
    """Per (sigma, diagnosis, arm by its label), each class's cell, over the conditions in
    sensor noise the oracle told the truth or the nominal faults, on time (a diagnoser's
    conditions are the diagnosis section's)."""
    cells: dict[CellKey, dict[str, ClassCell]] = {}
    for condition, _ in pairs:
        if condition.noise_mode != "sensor" or condition.detection_delay \
                or condition.diagnosed_fault not in (-1, "nominal") \
                or condition.diagnosis is not Diagnosis.ORACLE:
            continue
        key = (condition.noise, condition.diagnosed_fault, condition.label)
        if key in cells:
            continue
        by_class: dict[str, list[TrialRecord]] = {}
        for trial in condition.trials:
            by_class.setdefault(fault_class(trial.fault), []).append(trial)
        cells[key] = {label: _cell(trials, floor, condition)
                      for label, trials in by_class.items()}
    return cells


def _lowest(cells: dict[CellKey, dict[str, ClassCell]], arms: Sequence[str], sigma: float,
            label: str) -> tuple[tuple[str, ClassCell] | None, list[Comparison]]:
    """The arm with the lowest mean on ``label``, and it against the next."""
    rivals = {}
    for a in arms:
        found = cells.get((sigma, -1, a), {}).get(label)
        if found is not None and found.counted:
            rivals[a] = found
    ranked = sorted(rivals, key=lambda a: rivals[a].max_imbalance)
    if not ranked:
        return None, []
    best = ranked[0]
    if len(ranked) < 2:
        return (best, rivals[best]), []
    return (best, rivals[best]), [Comparison(label, best, ranked[1], paired(
        rivals[best].counted, rivals[ranked[1]].counted))]


def _sensor_costs(cells: dict[CellKey, dict[str, ClassCell]], arms: Sequence[str],
                  sigma: float, label: str) -> dict[str, Difference]:
    """A sensor fault against its twin, per arm that counted trials of both (Welch's)."""
    costs = {}
    for a in arms:
        found = cells.get((sigma, -1, a), {})
        twin, faulty = found.get(sensor_twin(label)), found.get(label)
        if twin is not None and faulty is not None and twin.counted and faulty.counted:
            costs[a] = unpaired(faulty.counted, twin.counted)
    return costs


def _grouped(label: str, costs: dict[str, Difference]) -> list[Comparison]:
    """One row per difference: the arms with the very same one (nothing varied, say) in
    one row."""
    grouped: dict[Difference, list[str]] = {}
    for arm, difference in costs.items():
        grouped.setdefault(difference, []).append(arm)
    return [Comparison(", ".join(group), label, sensor_twin(label), difference)
            for difference, group in grouped.items()]


def findings(cells: dict[CellKey, dict[str, ClassCell]], arms: list[str], sigma: float,
             sized: list[str], sensed: dict[str, str]) -> Findings:
    """The findings at ``sigma``: how close N = 1 MPC comes to the limit, the lowest arm
    on the class it misses most, what a wrong magnitude costs MPC, what a faulty sensor
    costs each arm."""
    mpc = controller_label("mpc")
    base = cells.get((sigma, -1, mpc), {})
    # tank and valve faults here; what a sensor fault costs is its own comparison
    acting = {label: c for label, c in base.items() if "sensor_" not in label and c.counted
              and c.limit_max > 0}
    short = sorted(((c.max_imbalance / c.limit_max, label) for label, c in acting.items()
                    if c.max_imbalance > AT_LIMIT * c.limit_max), reverse=True)
    lowest, comparisons = _lowest(cells, arms, sigma, short[0][1]) if short else (None, [])
    for label in sized:
        truth = base.get(label)
        wrong = cells.get((sigma, "nominal", mpc), {}).get(label)
        if truth is not None and wrong is not None and truth.counted and wrong.counted:
            comparisons.append(Comparison(f"{mpc} on {label}", "told the default magnitude",
                                          "told the truth", paired(wrong.counted, truth.counted)))
    higher: dict[str, bool] = {}
    for label in sensed:
        costs = _sensor_costs(cells, arms, sigma, label)
        comparisons += _grouped(label, costs)
        for arm, difference in costs.items():
            higher[arm] = higher.get(arm, False) or difference.verdict == "higher"
    return Findings(sigma, short, [label for label, c in acting.items()
                                   if c.max_imbalance <= AT_LIMIT * c.limit_max],
                    lowest, comparisons, [a for a in arms if higher.get(a)],
                    [a for a in arms if a in higher and not higher[a]])


def learner_against_mpc(cells: dict[CellKey, dict[str, ClassCell]], classes: list[str],
                        sigmas: list[float]) -> list[Comparison]:
    """neural RL minus N = 1 MPC in maximum imbalance on every class both counted trials
    of, at each sigma, told the truth, paired over the same trials (the paper's conclusion
    says RL suits faults that "render nominal goal states unfeasible": these rows say on
    which classes a learner does better)."""
    learner, mpc = controller_label("neural_rl"), controller_label("mpc")
    found = []
    for sigma in sigmas:
        ours, theirs = cells.get((sigma, -1, learner), {}), cells.get((sigma, -1, mpc), {})
        for label in classes:
            first, second = ours.get(label), theirs.get(label)
            if first is not None and second is not None and first.counted and second.counted:
                found.append(Comparison(f"{label}, sigma = {sigma:g}", learner, mpc,
                                        paired(first.counted, second.counted)))
    return found


def fault_classes(pairs: list[Evaluated], floor: Floor) -> FaultNumbers | None:
    """The section's numbers, or None when no condition has a table here."""
    cells = class_cells(pairs, floor)
    if not cells:
        return None
    classes = list(dict.fromkeys(label for found in cells.values() for label in found))
    arms = sorted({a for _, _, a in cells}, key=lambda a: (a.split()[0], a))
    sigmas = sorted({s for s, _, _ in cells})
    sizes = {sigma: sorted({c.refused + len(c.counted) for (s, d, _), found in cells.items()
                            if s == sigma and d == -1 for c in found.values()})
             for sigma in sigmas}
    inexact = sorted({t.fault for c, _ in pairs for t in c.trials
                      if not floor.exact(*where_of(c, t.fault))})
    sized = [c for c in classes if "=" in c]
    sensed = {c: sensor_twin(c) for c in classes if "sensor_" in c and sensor_twin(c) in classes}
    return FaultNumbers(
        cells, classes, arms, sigmas, sizes, inexact,
        sized, [a for a in arms if any((s, "nominal", a) in cells for s in sigmas)], sensed,
        findings(cells, arms, sigmas[0], sized, sensed),
        learner_against_mpc(cells, classes, sigmas))
