"""``report.md`` of an evaluated campaign: what is missing or left out first, and a word
on small samples, then the sections whose numbers the campaign has (faults beyond leaks
or beyond the paper, the paper's, the diagnosis, faults that grow), the scoreboard, then every condition (a
figure of each one's means against the limit, and a table with why its trials were left
out).

Renders an ``analysis.evaluation.Evaluation``, the sections through their own modules;
``evaluate`` calls ``write``.
"""
from __future__ import annotations

from pathlib import Path

from c130_bringup.analysis.evaluation import Evaluation
from c130_bringup.analysis.report import (
    beyond,
    diagnosis,
    faults,
    figures,
    in_time,
    paper,
    scoreboard,
    wear,
)
from c130_bringup.analysis.report.tables import (
    CUT_NOTE,
    RESPONSE_NOTE,
    decision_ms,
    left_out,
    mean_ci,
    per_step,
    plural,
    table,
)
from c130_bringup.analysis.summary import decision_cost


def _opening(numbers: Evaluation) -> list[str]:
    """What is missing or left out, and what the numbers are made of."""
    lines = ["# Evaluation of the campaign in `" + str(numbers.directory) + "`", ""]
    planned = (f"campaign.json plans ({len(numbers.pairs)})" if numbers.planned
               else f"under `{numbers.directory}` ({len(numbers.pairs)}; no campaign.json "
               "says what was planned)")
    if numbers.shortfalls:
        lines += [f"**Missing or incomplete: {len(numbers.shortfalls)} of "
                  f"{len(numbers.pairs)} conditions.** The tables below hold only what was "
                  "recorded.", ""]
        lines += [f"- `{name}`: {why}" for name, why in numbers.shortfalls] + [""]
    else:
        lines += [f"Every condition {planned} is here with all its trials.", ""]
    if numbers.leftovers:
        paths = " ".join(str(numbers.directory / name) for name in numbers.leftovers)
        n = len(numbers.leftovers)
        lines += [f"Left out: {n} condition director{'y' if n == 1 else 'ies'} "
                  "campaign.json no longer plans (an earlier config's), "
                  + ", ".join(f"`{name}`" for name in numbers.leftovers)
                  + f"; `rm -r {paths}` removes {'it' if n == 1 else 'them'}.", ""]
    lines += [
        "Every number below was computed from the bags alone (true levels; 95% confidence "
        "intervals by Student's t). `trials.csv` has one row per trial, `summary.csv` one per "
        "condition. " + (f"{plural(numbers.excluded, 'trial')} "
                         f"{'is' if numbers.excluded == 1 else 'are'} left out of the means, "
                         "each for the reason given in the last table and in `trials.csv`'s "
                         "`excluded` column." if numbers.excluded
                         else "No trial is left out of the means."), ""]
    if numbers.small:
        counts = ", ".join(f"{plural(s.conditions, 'condition')} "
                           f"{'counts' if s.conditions == 1 else 'count'} "
                           + plural(s.trials, "trial") for s in numbers.small)
        stretch = " and ".join(f"{s.t:.1f} times at n = {s.trials}" for s in numbers.small
                               if s.t is not None)
        lines += [f"**Small samples.** {counts}. "
                  + (f"Student's t stretches the standard error {stretch} into the 95% "
                     "interval: intervals over so few trials are wide, and where a "
                     "comparison finds no difference it says little. " if stretch else "")
                  + ("A single trial has no interval at all. "
                     if any(s.t is None for s in numbers.small) else "")
                  + "More trials (`trials`) narrow them.", ""]
    if numbers.cut_at_zero:
        lines += [CUT_NOTE, ""]
    return lines


def _every_condition(numbers: Evaluation) -> list[str]:
    figures.conditions_figure(numbers.directory / "fig_conditions.png", numbers.pairs,
                              numbers.limits)
    lines = ["## Every condition", "", "![conditions](fig_conditions.png)", "",
             "Each condition's mean maximum and total imbalance with its 95% interval (cut at "
             "0), and the limit for the same trials (black tick).", ""] + table(
        ("condition", "trials counted", "left out (why)", "max imbalance", "total imbalance",
         "decision ms", "model evaluations / step", "response ms (mean, max)"),
        ([condition.name, str(row["trials"]), str(row["excluded"]) + (
            f" ({left_out(numbers.left_out[condition.name])})" if row["excluded"] else ""),
          mean_ci(row, "max_imbalance"), mean_ci(row, "total_imbalance"),
          decision_ms(row), per_step(row["evaluations_per_step"]),
          f"{row['mean_response_ms']:.2f}, {row['max_response_ms']:.2f}"]
         for condition, row in numbers.pairs))
    if any(decision_cost(row)[1] for _, row in numbers.pairs if row["trials"]):
        lines += [RESPONSE_NOTE, ""]
    return lines


def write(numbers: Evaluation) -> Path:
    """The figures and report.md, into the campaign's directory: the report's path."""
    directory = numbers.directory
    lines = _opening(numbers)
    # a campaign with faults or conditions beyond the paper's opens with them; the
    # paper's sections follow
    if numbers.time:
        lines += in_time.section(directory, numbers.time)
    if numbers.faults:
        lines += faults.section(numbers.faults)
    if numbers.beyond:
        lines += beyond.section(directory, numbers.beyond)
    if numbers.paper:
        lines += paper.section(directory, numbers.paper)
    if numbers.diagnosis:
        lines += diagnosis.section(directory, numbers.diagnosis)
    if numbers.wear:
        lines += wear.section(numbers.wear)
    lines += scoreboard.section(numbers.scoreboard)
    lines += _every_condition(numbers)
    report = directory / "report.md"
    report.write_text("\n".join(lines).rstrip("\n") + "\n")
    return report
