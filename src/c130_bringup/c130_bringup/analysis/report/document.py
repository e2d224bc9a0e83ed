"""``report.md`` of an evaluated campaign: what is missing first, then the sections whose
numbers the campaign has (faults beyond leaks or beyond the paper, the paper's, the
diagnosis), then every condition with why its trials were left out.

Renders an ``analysis.evaluation.Evaluation``, the sections through their own modules;
``evaluate`` calls ``write``.
"""
from __future__ import annotations

from pathlib import Path

from c130_bringup.analysis.evaluation import Evaluation
from c130_bringup.analysis.report import beyond, diagnosis, faults, paper
from c130_bringup.analysis.report.tables import left_out, mean_ci, table


def _opening(numbers: Evaluation) -> list[str]:
    """What is missing, and what the numbers are made of."""
    lines = ["# Evaluation of the campaign in `" + str(numbers.directory) + "`", ""]
    if numbers.shortfalls:
        lines += [f"**Missing or incomplete: {len(numbers.shortfalls)} of "
                  f"{len(numbers.pairs)} conditions.** The tables below hold only what was "
                  "recorded.", ""]
        lines += [f"- `{name}`: {why}" for name, why in numbers.shortfalls] + [""]
    else:
        lines += [f"Every planned condition ({len(numbers.pairs)}) is here with all its "
                  "trials.", ""]
    return lines + [
        "Every number below was computed from the bags alone (true levels; 95% confidence "
        "intervals by Student's t). `trials.csv` has one row per trial, `summary.csv` one per "
        "condition. " + (f"{numbers.excluded} trials are left out of the means, each for the "
                         "reason given in the last table and in `trials.csv`'s `excluded` "
                         "column." if numbers.excluded else "No trial is left out of the means."),
        ""]


def _every_condition(numbers: Evaluation) -> list[str]:
    return ["## Every condition", ""] + table(
        ("condition", "trials counted", "left out (why)", "max imbalance", "total imbalance",
         "decision ms", "model evaluations / step", "response ms (mean, max)"),
        ([condition.name, str(row["trials"]), str(row["excluded"]) + (
            f" ({left_out(numbers.left_out[condition.name])})" if row["excluded"] else ""),
          mean_ci(row, "max_imbalance"), mean_ci(row, "total_imbalance"),
          f"{row['mean_decision_ms']:.3f}", f"{row['evaluations_per_step']:.1f}",
          f"{row['mean_response_ms']:.2f}, {row['max_response_ms']:.2f}"]
         for condition, row in numbers.pairs))


def write(numbers: Evaluation) -> Path:
    """The figures and report.md, into the campaign's directory: the report's path."""
    directory = numbers.directory
    lines = _opening(numbers)
    # a campaign with faults or conditions beyond the paper's opens with them; the
    # paper's sections follow
    if numbers.faults:
        lines += faults.section(numbers.faults)
    if numbers.beyond:
        lines += beyond.section(directory, numbers.beyond)
    lines += paper.section(directory, numbers.paper)
    if numbers.diagnosis:
        lines += diagnosis.section(directory, numbers.diagnosis)
    lines += _every_condition(numbers)
    report = directory / "report.md"
    report.write_text("\n".join(lines).rstrip("\n") + "\n")
    return report
