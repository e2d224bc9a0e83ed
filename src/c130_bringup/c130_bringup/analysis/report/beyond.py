"""The report's section "Beyond the paper": each arm against sensor noise and the limit,
under process noise, with a late or wrong diagnosis, what each decision cost, and the
paper's question answered in one sentence over a table of the differences that decide it.

Renders ``analysis.beyond.BeyondNumbers``; ``document`` puts it in the report.
"""
from __future__ import annotations

from pathlib import Path

from c130_bringup.analysis.beyond import MPC_ESTIMATOR, Answer, BeyondNumbers, LateDiagnosis
from c130_bringup.analysis.comparisons import Comparison
from c130_bringup.analysis.labels import told_words
from c130_bringup.analysis.report import figures
from c130_bringup.analysis.report.paper import closeness_tables, sweep_tables
from c130_bringup.analysis.report.tables import (
    RESPONSE_NOTE,
    decision_ms,
    findings,
    mean_ci,
    per_step,
    table,
)
from c130_bringup.analysis.summary import decision_cost
from c130_bringup.analysis.sweeps import Points


def _introduction(numbers: BeyondNumbers) -> str:
    """What the section compares, as far as the campaign has it."""
    sides = [side for side, present in (
        ("MPC with the state estimator (`estimator: kalman`)", numbers.estimator),
        ("a learning controller whose value depends on the state (`neural_rl`, a Q-network "
         "trained ahead)", numbers.learner)) if present]
    tables = [what for what, present in (
        ("sensor noise", numbers.sensor), ("process noise", numbers.process),
        ("a late or wrong diagnosis", numbers.late)) if present]
    sentences = [f"What a control engineer would give each side: {' and '.join(sides)}, "
                 "beside the arms on raw measurements."] if sides else []
    sentences.append("Below, each arm under " + ", ".join(tables[:-1])
                     + (" and " if len(tables) > 1 else "") + tables[-1]
                     + ", told the fault by the oracle (the fault injector).")
    if numbers.sensor:
        sentences.append("The dashed line is the limit no controller can beat "
                         "(`best_achievable`).")
    return " ".join(sentences)


def _at(sigmas: list[float]) -> str:
    """``sigma = 0; `` where every row is at one noise level (else a column says)."""
    return f"sigma = {sigmas[0]:g}; " if len(sigmas) == 1 else ""


def _late(late: LateDiagnosis) -> list[str]:
    sigmas = sorted({sigma for _, sigma in late.arms})
    apart = len(sigmas) > 1  # a column for sigma

    def row(label: str, sigma: float) -> list[str]:
        timely = late.timely.get((label, sigma))
        return [label, *([f"{sigma:g}"] if apart else []),
                mean_ci(timely, "max_imbalance") if timely else "",
                *(mean_ci(late.late[(label, sigma, *k)], "max_imbalance")
                  if (label, sigma, *k) in late.late else "" for k in late.columns)]

    return [f"**A late or wrong diagnosis** ({_at(sigmas)}mean maximum imbalance [95% CI]; "
            "delay in steps after the leak's onset)", ""] + table(
        ("controller", *(["sigma"] if apart else []), "timely, correct",
         *(told_words(*k) for k in late.columns)), (row(*arm) for arm in late.arms))


def _verdict(comparison: Comparison | None) -> str:
    return comparison.difference.verdict if comparison and comparison.difference else ""


def _estimator_clause(answer: Answer) -> str:
    """What the estimator gives MPC, and where that leaves it among the arms."""
    side = _verdict(answer.estimator)
    if side != "lower":
        return ("given a state estimator, MPC is higher than on raw measurements" if side else
                "given a state estimator, MPC is no different from MPC on raw measurements")
    best = answer.growth[0].arm
    if best == MPC_ESTIMATOR:
        runner = answer.runner_up
        ending = ("the most robust of all here" if runner is None or _verdict(runner) else
                  f"level with {runner.second} here (no difference found)")
    else:
        ending = (f"behind {best} here" if _verdict(answer.estimator_to_best) else
                  f"level with {best} here (no difference found)")
    return ("given a state estimator, MPC is lower than on raw measurements: the noise "
            "sensitivity was never model-based control's, it was acting on raw measurements, "
            "and a model-based controller with the filter a control engineer would add is "
            + ending)


def _learner_clause(answer: Answer) -> str:
    side = _verdict(answer.learner)
    if side == "lower":
        return ("on raw measurements the learning controller (neural RL) is more robust than "
                "MPC: it was trained on noisy measurements and learned not to chase them, "
                "while MPC takes each one at its word")
    if side == "higher":
        return ("on raw measurements the learning controller (neural RL) is less robust than "
                "MPC: its network acts on the same noisy measurements MPC does")
    return "on raw measurements the learning controller (neural RL) and MPC cannot be told apart"


def _answer(answer: Answer) -> list[str]:
    lines = ["**The paper's question, answered here.** Which is more robust to noise, "
             "model-based or learning-based fault-tolerant control? Mean maximum imbalance "
             f"at sigma = {answer.low:g} and {answer.high:g} (sensor noise), and the growth "
             "between them:", ""]
    lines += [f"- {g.arm}: {g.at_low:.1f} -> {g.at_high:.1f} "
              f"(x{g.growth:.2f}; {g.to_limit:.2f} times the limit at sigma = {answer.high:g})"
              for g in answer.growth]
    best, runner = answer.growth[0], answer.runner_up
    clauses = [f"At sigma = {answer.high:g} the lowest mean is {best.arm}'s "
               f"({best.at_high:.1f}, the limit being {answer.limit:.1f})"
               + ("" if runner is None else f", below {runner.second}'s" if _verdict(runner)
                  else f", level with {runner.second}'s")]
    if answer.learner:
        clauses.append(_learner_clause(answer))
    if answer.estimator:
        clauses.append(_estimator_clause(answer))
    rows = [c for c in (runner, answer.learner, answer.estimator, answer.estimator_to_best)
            if c is not None]
    return lines + ["", "**Answer.** " + "; ".join(clauses) + ".", "",
                    "Each row is the paired difference in maximum imbalance at sigma = "
                    f"{answer.high:g} over the same trials (the same faults and noise draws), "
                    "first minus second, with its 95% interval; where the interval holds 0, "
                    "no difference is found.", ""] + findings(rows)


def _process(process: Points) -> list[str]:
    return ["**Process noise** (the authors' semantics: the state itself is perturbed "
            "after every step)", ""] + table(
        ("controller", "sigma", "max imbalance", "total imbalance", "model evaluations / step"),
        ([label, f"{sigma:g}", mean_ci(row, "max_imbalance"),
          mean_ci(row, "total_imbalance"), per_step(row["evaluations_per_step"])]
         for label, points in process.items()
         for sigma, (_, row) in sorted(points.items())))


def section(directory: Path, numbers: BeyondNumbers) -> list[str]:
    """The section, its figure drawn into ``directory``."""
    lines = ["## Beyond the paper", "", _introduction(numbers), ""]
    if numbers.sensor:
        figures.sweep_figure(directory / "fig_beyond_noise.png", numbers.sensor,
                             "sensor noise sigma",
                             "Beyond the paper: imbalance against sensor noise")
        lines += ["![beyond noise](fig_beyond_noise.png)", ""]
        lines += sweep_tables(numbers.sensor, "sigma") + closeness_tables(numbers.sensor,
                                                                          "sigma")
    if numbers.process:
        lines += _process(numbers.process)
    if numbers.late:
        lines += _late(numbers.late)
    if numbers.sensor:
        at = _at(sorted({row["noise"] for _, row in numbers.costs})) or \
            "each arm at its lowest sensor noise; "
        lines += [f"**What each decision cost** ({at}the same counting for all: "
                  "single-state model steps, learning at start-up included; neural RL's "
                  "training is offline, see docs/beyond.md)", ""] + table(
            ("controller", "model evaluations / step", "decision ms"),
            ([label, per_step(row["evaluations_per_step"]), decision_ms(row)]
             for label, row in numbers.costs))
        if any(decision_cost(row)[1] for _, row in numbers.costs):
            lines += [RESPONSE_NOTE, ""]
        if numbers.answer:
            lines += _answer(numbers.answer)
    return lines
