"""The report's sections on the paper's results: the noise sweep (Figure 1) with how close
each controller comes to the limit, the density sweep (Figure 2), the combined case
(Table 3), a representative trial per controller and the policy each really ran.

Renders ``analysis.paper.PaperNumbers``; ``document`` puts it in the report. The sweep tables
are shared with ``beyond``.
"""
from __future__ import annotations

from pathlib import Path

from c130_bringup.analysis.limits import METRICS
from c130_bringup.analysis.paper import PaperNumbers
from c130_bringup.analysis.report import figures
from c130_bringup.analysis.report.tables import mean_ci, ratio, table
from c130_bringup.analysis.sweeps import Sweep

LIMIT_NOTE = ("The dashed line is the limit: the lowest imbalance any valve sequence reaches "
              "on the noiseless model for the same trials' faults (`ros2 run c130_bringup "
              "best_achievable`).")


def _header(sweep: Sweep, axis: str) -> list[str]:
    return ["controller", *(f"{axis} = {v:g}" for v in sweep.values)]


def sweep_tables(sweep: Sweep, axis: str) -> list[str]:
    """Each metric's mean [95% CI] per controller and value."""
    lines: list[str] = []
    for metric in METRICS:
        lines += [f"**{figures.METRIC_NAMES[metric].capitalize()}** (mean [95% CI], "
                  f"{len(sweep.values)} values of {axis})", ""]
        lines += table(_header(sweep, axis), (
            [label] + [mean_ci(points[v][1], metric) if v in points else ""
                       for v in sweep.values]
            for label, points in sweep.points.items()))
    return lines


def closeness_tables(sweep: Sweep, axis: str) -> list[str]:
    """How far above the limit each controller's means are, metric by metric."""
    lines: list[str] = []
    for metric in METRICS:
        lines += [f"**How close to the limit: {figures.METRIC_NAMES[metric]}** (the mean / "
                  "the best achievable for the same trials' faults; 1.00 is the limit)", ""]
        lines += table(_header(sweep, axis), (
            [label] + [
                ratio(sweep.closeness[label][v][metric], "n/a (no leak)") if v in points else ""
                for v in sweep.values]
            for label, points in sweep.points.items()))
    return lines


def _sweeps(directory: Path, numbers: PaperNumbers) -> list[str]:
    lines: list[str] = []
    if numbers.noise:
        figures.sweep_figure(directory / "fig_noise.png", numbers.noise, "sensor noise sigma",
                             "Imbalance against sensor noise (Table 1 parameters)")
        lines += ["## Sensor noise (the paper's Figure 1)", "", "![noise](fig_noise.png)", "",
                  LIMIT_NOTE, ""]
        lines += sweep_tables(numbers.noise, "sigma") + closeness_tables(numbers.noise, "sigma")
    if numbers.density:
        figures.sweep_figure(directory / "fig_density.png", numbers.density,
                             "sampling density rho", "Imbalance against sampling density "
                             "(sigma = 0, online RL epsilon = 0.2)")
        lines += ["## Sampling density (the paper's Figure 2)", "",
                  "![density](fig_density.png)", ""] + sweep_tables(numbers.density, "rho")
    return lines


def _combined(numbers: PaperNumbers) -> list[str]:
    if not numbers.combined:
        return []
    lines = ["## The combined case (the paper's Table 3: sigma = 0.05, rho = 0.5)", ""] + table(
        ("controller", "noise semantics", "max imbalance", "total imbalance", "paper: max",
         "paper: total"),
        ([condition.arm_label, condition.noise_mode,
          mean_ci(row, "max_imbalance"), mean_ci(row, "total_imbalance"),
          *(map(str, published) if published else ("", ""))]
         for (condition, row), published in numbers.combined))
    for arm, densities in numbers.elsewhere.items():
        lines += [f"Not in this table: {arm}, which ran at sigma = 0.05 only at rho = "
                  + " and ".join(f"{rho:g}" for rho in densities)
                  + " (the table compares like with like: every row at rho = 0.5, but "
                  "all_open, which samples nothing).", ""]
    return lines


def _policies(directory: Path, numbers: PaperNumbers) -> list[str]:
    if not numbers.policies:
        return []
    figures.policy_figure(directory / "fig_policies.png", numbers.policies)
    lines = ["## What policy each controller really ran", "",
             "Share of all decisions per valve configuration (V1 V2 VLA VRA V3 V4, 1 = open), "
             "per arm (MPC of each horizon apart, with the estimator apart) over every "
             "condition it ran: every noise level, density and diagnosis.", "",
             "![policies](fig_policies.png)", ""] + table(
        ("controller", "decisions", "distinct configurations", "most chosen"),
        ([label + (" *(applied)*" if policy.applied else ""), str(policy.decisions),
          str(policy.distinct),
          ", ".join(f"{bits} ({share:.0%})" for bits, share in policy.most_chosen)]
         for label, policy in numbers.policies.items()))
    if any(policy.applied for policy in numbers.policies.values()):
        lines += ["*(applied)*: a node of yours, which reports no decisions: its policy is "
                  "read from the commands the plant applied (/fuel/valves), step by step.", ""]
    return lines


def section(directory: Path, numbers: PaperNumbers) -> list[str]:
    """The paper's sections, their figures drawn into ``directory``."""
    lines = _sweeps(directory, numbers) + _combined(numbers)
    if numbers.representative:
        figures.trials_figure(directory / "fig_trials.png", numbers.representative)
        applied = any(numbers.policies[label].applied for label in numbers.representative)
        lines += [f"## A representative trial per controller (sigma = {numbers.lowest:g})", "",
                  "The leak trial nearest its condition's median maximum imbalance; under it, "
                  "the valves the controller chose" + (" (for a node of yours, those the "
                  "plant applied)" if applied else "") + ".", "", "![trials](fig_trials.png)",
                  ""]
    return lines + _policies(directory, numbers)
