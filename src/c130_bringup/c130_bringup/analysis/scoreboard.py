"""The numbers of the section "Scoreboard" and of ``scoreboard.csv``: a row per condition
(its controller, who told it the fault, who predicted) and fault family
(``labels.FAMILIES``), with how it did there in control, diagnosis, prognosis and cost,
each number with its 95% interval, and each row against the lowest of its family and
noise level, paired over the same trials.

Every number is a mean or a share of a column of trials.csv (``summary.trial_row``) over
the row's counted trials, but the ratios, which divide the mean by the limit for the same
trials (``limits.Floor``): so each row can be traced to trials.csv, and a column it gains
(the prognosis metrics of a prognoser, issue 31) is read where it is there and left empty
(not measured) where it is not. ``evaluation`` builds the rows, ``evaluate`` writes the
CSV, ``report.scoreboard`` renders them.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from c130_bringup.analysis.comparisons import Difference, paired
from c130_bringup.analysis.labels import FAMILIES, command_name, fault_family
from c130_bringup.analysis.limits import METRICS, Floor
from c130_bringup.analysis.results import Evaluated, EvaluatedCondition, TrialRecord
from c130_bringup.analysis.summary import trial_row
from c130_bringup.analysis.sweeps import first_by
from c130_bringup.experiment.conditions import Diagnosis
from c130_fuel_sim import metrics

#: (value, low, high): a mean or a share with its 95% interval; a NaN value where nothing
#: was measured (no trial of the row has the column), NaN bounds where there is no
#: interval (a mean of one trial).
Estimate = tuple[float, float, float]
NOT_MEASURED: Estimate = (float("nan"), float("nan"), float("nan"))
#: The scores of a row, in the CSV's order: control, diagnosis, prognosis, cost.
CONTROL = ("max_imbalance", "max_imbalance_ratio", "total_imbalance",
           "total_imbalance_ratio", "stranded_fuel")
DIAGNOSIS = ("detection_rate", "false_alarm_rate", "isolation_rate",
             "detection_delay_steps", "isolation_delay_steps", "detection_fraction")
PROGNOSIS = ("alpha_lambda_10_rate", "alpha_lambda_20_rate", "prognosis_ra",
             "prognostic_horizon")
COST = ("mean_decision_ms", "mean_response_ms", "diagnosis_ms", "prognosis_ms")
SCORES = CONTROL + DIAGNOSIS + PROGNOSIS + COST
#: What may be read as a mean of trials.csv's column of the same name over every trial
#: of the row that has a value there (a controller of yours reports no decision ms, an
#: oracle no diagnosis ms, a campaign without a prognoser no prognosis, a prognoser of
#: yours no prognosis ms).
MEANS = ("max_imbalance", "total_imbalance", "stranded_fuel", "prognosis_ra",
         "prognostic_horizon", "mean_decision_ms", "mean_response_ms", "diagnosis_ms",
         "prognosis_ms")
#: A share of trials.csv's 0/1 column, by score.
SHARES = {"false_alarm_rate": "false_alarm", "isolation_rate": "isolated",
          "alpha_lambda_10_rate": "alpha_lambda_10", "alpha_lambda_20_rate": "alpha_lambda_20"}
COLUMNS = ("condition", "controller", "diagnosis", "prognoser", "noise", "noise_mode",
           "family", "trials", "left_out", "limit_max_imbalance", "limit_total_imbalance",
           *(f"{score}{end}" for score in SCORES for end in ("", "_low", "_high")),
           "compared_with", "max_imbalance_difference", "max_imbalance_difference_low",
           "max_imbalance_difference_high", "paired_trials")


def told_by(condition: EvaluatedCondition) -> str:
    """Who told the condition's controller the fault, and what where it was late or
    wrong: ``oracle``, ``oracle, delay 5``, ``our diagnoser``, ``no diagnosis``."""
    if condition.diagnosis is Diagnosis.ORACLE:
        return ", ".join(filter(None, ["oracle", condition.told]))
    return condition.told


def predicted_by(condition: EvaluatedCondition) -> str:
    """Who predicted in the condition: ``none``, ``our prognoser``, or one of the user's
    by the program its command runs."""
    if condition.prognoser_command:
        return f"prognoser {command_name(condition.prognoser_command)}"
    return "our prognoser" if condition.prognoser == "ours" else condition.prognoser


def _number(value: Any) -> float | None:
    """A trials.csv value as a number; None where it holds none ('', NaN, absent)."""
    if value is None or value == "":
        return None
    number = float(value)
    return None if math.isnan(number) else number


def _column(rows: Iterable[dict[str, Any]], name: str) -> list[float]:
    return [x for x in (_number(row.get(name)) for row in rows) if x is not None]


def _mean(values: Sequence[float]) -> Estimate:
    return metrics.mean_ci95(values) if values else NOT_MEASURED


def _share(values: Sequence[float]) -> Estimate:
    return metrics.share_ci95(values) if values else NOT_MEASURED


def _ratio(mean: Estimate, limit: float) -> Estimate:
    """A mean over the (fixed) limit of the same trials, its interval with it; not
    measured where the limit is 0 (nothing to divide by) or there are no trials."""
    if not limit > 0:
        return NOT_MEASURED
    return mean[0] / limit, mean[1] / limit, mean[2] / limit


def scores(rows: Sequence[dict[str, Any]], limit: dict[str, float], faulty: bool
           ) -> dict[str, Estimate]:
    """The scores of trials.csv ``rows`` (one family's counted trials of one condition);
    ``limit``: the mean limit over them by metric; ``faulty``: they hold a fault (else
    there is nothing to detect)."""
    found = {name: _mean(_column(rows, name)) for name in MEANS}
    found |= {score: _share(_column(rows, column)) for score, column in SHARES.items()}
    for metric in METRICS:
        found[f"{metric}_ratio"] = _ratio(found[metric], limit[metric])
    # the DX competitions' delays: of a detection that was no false alarm, of the last
    # change of a diagnosis that names the truth
    found["detection_rate"] = _share([1 - m for m in _column(rows, "missed")]) if faulty \
        else NOT_MEASURED
    found["detection_delay_steps"] = _mean(_column(
        [r for r in rows if _number(r.get("false_alarm")) == 0], "detection_delay_steps"))
    found["isolation_delay_steps"] = _mean(_column(
        [r for r in rows if _number(r.get("isolated")) == 1], "isolation_delay_steps"))
    # how far a fault had grown when it was found (1 for one that strikes at once): of a
    # detection that was no false alarm, as the delay
    found["detection_fraction"] = _mean(_column(
        [r for r in rows if _number(r.get("false_alarm")) == 0], "detection_fraction"))
    return {score: found[score] for score in SCORES}


@dataclass(frozen=True)
class Score:
    """A condition on one fault family: its scores over the family's counted trials, and
    its maximum imbalance against the lowest row of its family and noise."""

    condition: EvaluatedCondition
    family: str
    trials: tuple[TrialRecord, ...]
    """The family's counted trials."""
    left_out: int
    """The family's trials left out (trials.csv's ``excluded``)."""
    limit: dict[str, float]
    """The mean limit over ``trials``, by metric (NaN with none)."""
    scores: dict[str, Estimate]
    compared_with: str = ""
    """The condition of the lowest row of its family and noise (itself for that row; ''
    for a row without trials)."""
    difference: Difference | None = None
    """Its maximum imbalance minus the lowest row's, paired (None for the lowest row, or
    under two pairs)."""

    @property
    def by_the_oracle(self) -> bool:
        """Its controller was told the truth on time by the oracle: the yardstick of a
        diagnosis, not a test of one."""
        return self.condition.diagnosis is Diagnosis.ORACLE and not self.condition.told

    def row(self) -> dict[str, Any]:
        """Its row of scoreboard.csv: empty where nothing was measured."""
        c, d = self.condition, self.difference
        row: dict[str, Any] = {
            "condition": c.name, "controller": c.label, "diagnosis": told_by(c),
            "prognoser": predicted_by(c), "noise": c.noise, "noise_mode": c.noise_mode,
            "family": self.family, "trials": len(self.trials), "left_out": self.left_out,
            "limit_max_imbalance": self.limit["max_imbalance"],
            "limit_total_imbalance": self.limit["total_imbalance"],
            "compared_with": self.compared_with,
            "max_imbalance_difference": d.mean if d else "",
            "max_imbalance_difference_low": d.low if d else "",
            "max_imbalance_difference_high": d.high if d else "",
            "paired_trials": d.trials[0] if d else ""}
        for score, (value, low, high) in self.scores.items():
            row |= {score: value, f"{score}_low": low, f"{score}_high": high}
        return {k: "" if isinstance(v, float) and math.isnan(v) else v for k, v in row.items()}


@dataclass
class Scoreboard:
    """The rows of scoreboard.csv and of the section."""

    scores: list[Score]
    """By condition in the campaign's order (a repeated one once), then by family in
    ``FAMILIES`` order."""
    families: list[str]
    """The families the campaign's trials fall in."""
    absent: list[str]
    """The families none of them falls in: no rows."""


def _score(condition: EvaluatedCondition, family: str, floor: Floor) -> Score:
    trials = [t for t in condition.trials if fault_family(t.fault) == family]
    counted = tuple(t for t in trials if t.counted)
    limit = floor(condition, counted) if counted else {m: float("nan") for m in METRICS}
    return Score(condition, family, counted, len(trials) - len(counted), limit,
                 scores([trial_row(t) for t in counted], limit, family != "no fault"))


def _against_the_lowest(rows: list[Score]) -> list[Score]:
    """Each row with the lowest (by mean maximum imbalance) of its family, noise
    semantics and level, and its paired difference from it."""
    groups: dict[tuple[str, str, float], list[Score]] = {}
    for s in rows:
        groups.setdefault((s.family, s.condition.noise_mode, s.condition.noise), []).append(s)
    lowest = {key: min((s for s in group if s.trials), default=None,
                       key=lambda s: s.scores["max_imbalance"][0])
              for key, group in groups.items()}
    compared = []
    for s in rows:
        best = lowest[(s.family, s.condition.noise_mode, s.condition.noise)]
        if best is not None and s.trials:
            s = replace(s, compared_with=best.condition.name,
                        difference=None if s is best else paired(s.trials, best.trials))
        compared.append(s)
    return compared


def scoreboard(pairs: Sequence[Evaluated], floor: Floor) -> Scoreboard:
    """The scoreboard of the evaluated conditions: every condition gets a row for each
    family the campaign's trials fall in (with no trial counted where all of its were
    left out), a condition repeated (the same controller, diagnosis, prognoser and
    noise: the same trials again) once, by its first."""
    ran = {fault_family(t.fault) for c, _ in pairs for t in c.trials}
    families = [f for f in FAMILIES if f in ran]
    chosen = first_by(pairs, lambda c: (c.label, told_by(c), predicted_by(c), c.noise_mode,
                                        c.noise))
    rows = [_score(c, family, floor) for c, _ in chosen.values() for family in families]
    return Scoreboard(_against_the_lowest(rows), families,
                      [f for f in FAMILIES if f not in ran])
