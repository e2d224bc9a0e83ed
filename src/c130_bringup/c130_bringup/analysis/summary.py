"""The two CSV files of an evaluated campaign: a row of ``trials.csv`` per trial and a
row of ``summary.csv`` per condition (its means with their 95% intervals, its costs, how
its diagnoser did), with every float at full precision.

These files are the campaign's published numbers and must not change unless what they
measure does: the column lists are their format. Of ``analysis`` it imports only
``results``; ``evaluate`` writes the files, and the report's sections read the rows.
"""
from __future__ import annotations

import csv
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from c130_bringup.analysis.results import EvaluatedCondition, Summary, TrialRecord
from c130_fuel_sim import metrics

#: What trials.csv holds of a prognosis (the other lambdas are the report's).
PROGNOSIS_COLUMNS = ("prognosis_ra", "alpha_lambda_10", "alpha_lambda_20",
                     "prognostic_horizon")
TRIAL_COLUMNS = ("condition", "controller", "noise", "noise_mode", "density", "epsilon",
                 "trial", "seed", "fault", "diagnosed", "steps", "max_imbalance",
                 "total_imbalance", "stranded_fuel",
                 "missed_deadlines", "mean_decision_ms", "evaluations_per_step",
                 "mean_response_ms", "max_response_ms", "outcome", "excluded",
                 *metrics.DIAGNOSIS_METRICS, "diagnosis_ms", "diagnosis_evaluations",
                 "malformed_diagnoses", "duration", "mean_applied_delay", "max_applied_delay",
                 "max_decision_evaluations", *PROGNOSIS_COLUMNS, "prognosis_ms")
#: The trial columns the wall clock writes: two runs of the same trials differ in these
#: alone (in lockstep; a realtime condition's applied delays are the wall's too).
WALL_CLOCK_COLUMNS = ("mean_decision_ms", "mean_response_ms", "max_response_ms",
                      "diagnosis_ms", "prognosis_ms")
SUMMARY_COLUMNS = ("condition", "controller", "noise", "noise_mode", "density", "epsilon",
                   "estimator", "detection_delay", "diagnosed_fault", "diagnosis",
                   "planned", "trials", "excluded", "excluded_reasons", "max_imbalance_mean",
                   "max_imbalance_ci_low", "max_imbalance_ci_high", "total_imbalance_mean",
                   "total_imbalance_ci_low", "total_imbalance_ci_high", "stranded_fuel_mean",
                   "stranded_fuel_ci_low", "stranded_fuel_ci_high", "mean_decision_ms",
                   "evaluations_per_step", "mean_response_ms", "max_response_ms",
                   "isolated_share", "false_alarms", "missed", "diagnosis_ms",
                   "diagnosis_evaluations")
#: The metrics whose mean and 95% interval a summary row holds.
MEANS = ("max_imbalance", "total_imbalance", "stranded_fuel")

_ROW_FIELDS = tuple(name for name in TRIAL_COLUMNS if name in TrialRecord.__dataclass_fields__)


def trial_row(trial: TrialRecord) -> dict[str, Any]:
    """A row of trials.csv (the fields by name: ``asdict`` would copy every series)."""
    return {**{name: getattr(trial, name) for name in _ROW_FIELDS}, **trial.diagnosis,
            **{name: trial.prognosis.get(name, "")
               for name in (*PROGNOSIS_COLUMNS, "prognosis_ms")}}


def _diagnosis_columns(condition: EvaluatedCondition) -> Summary:
    """How the condition's diagnoses went, over every trial recorded (a refused trial was
    diagnosed all the same)."""
    told = [t.diagnosis for t in condition.trials if t.diagnosis]
    row: Summary = {
        "isolated_share": float(np.mean([d["isolated"] for d in told])) if told
        else float("nan"),
        "false_alarms": sum(d["false_alarm"] for d in told),
        "missed": sum(d["missed"] for d in told)}
    for cost in ("diagnosis_ms", "diagnosis_evaluations"):
        values = [d[cost] for d in told if d[cost] != ""]
        row[cost] = float(np.mean(values)) if values else ""
    return row


def summarize(condition: EvaluatedCondition) -> Summary:
    """The condition's row of summary.csv, over its counted trials."""
    counted = condition.counted()
    row: Summary = {
        "condition": condition.name, "controller": condition.controller,
        "noise": condition.noise, "noise_mode": condition.noise_mode,
        "density": condition.density, "epsilon": condition.epsilon,
        "estimator": condition.estimator, "detection_delay": condition.detection_delay,
        "diagnosed_fault": condition.diagnosed_fault, "diagnosis": condition.diagnosis,
        "planned": condition.planned if condition.planned is not None else "",
        "trials": len(counted), "excluded": len(condition.trials) - len(counted),
        "excluded_reasons": "; ".join(f"{reason}: {n}" for reason, n in
                                      sorted(condition.exclusions().items()))}
    for metric in MEANS:
        mean, low, high = metrics.mean_ci95([getattr(t, metric) for t in counted])
        row |= {f"{metric}_mean": mean, f"{metric}_ci_low": low, f"{metric}_ci_high": high}
    for cost in ("mean_decision_ms", "evaluations_per_step", "mean_response_ms"):
        values = [getattr(t, cost) for t in counted]
        row[cost] = float(np.nanmean(values)) if values and not np.isnan(values).all() \
            else float("nan")
    worst = [t.max_response_ms for t in counted if t.max_response_ms == t.max_response_ms]
    row["max_response_ms"] = max(worst) if worst else float("nan")
    return row | _diagnosis_columns(condition)


def decision_cost(row: Summary) -> tuple[float, bool]:
    """(mean ms, whether the plant measured it): what a decision of the condition's
    controller cost by its own account (/controller/decisions), or where it gives none (a
    node of the user's) the plant's response time, measurement out to command in (the
    middleware's delivery included)."""
    own = row["mean_decision_ms"]
    return (own, False) if own == own else (row["mean_response_ms"], True)


def bounded(mean: float, low: float, high: float) -> tuple[float, float, float, bool]:
    """A mean of a metric that cannot be negative (every one the report gives) with its
    95% interval cut at 0 where Student's t reaches below, and whether it was (the
    report's; summary.csv keeps Student's bounds as they are)."""
    return mean, max(low, 0.0), high, low < 0


def write_csv(path: Path, columns: Sequence[str], rows: Iterable[dict[str, Any]]) -> None:
    """Floats as Python writes them: the shortest text that reads back to the same double."""
    with open(path, "w", newline="") as out:
        writer = csv.DictWriter(out, columns, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(float(v)) if isinstance(v, (float, np.floating)) else v)
                             for k, v in row.items()})
