"""The report's section "Time and compute": the paper's conclusion (RL is "the preferred
candidate for system models subject to computational constraints", MPC "achieves faster
recovery" when "sample sizes are unconstrained") asked of the conditions whose time or
compute is not the paper's; each sweep against the limit at that period, who wins at each
value by a paired difference, score against compute, and how late realtime commands were.

Renders ``analysis.in_time.TimeNumbers``; ``document`` puts it in the report.
"""
from __future__ import annotations

import math
from pathlib import Path

from c130_bringup.analysis.in_time import KNOB_WORDS, TimeNumbers, Winner
from c130_bringup.analysis.report import figures
from c130_bringup.analysis.report.tables import interval, mean_ci, ratio, table, verdict


def _value(value: float) -> str:
    return "none" if math.isinf(value) else f"{value:g}"


def _sweep_tables(numbers: TimeNumbers) -> list[str]:
    lines: list[str] = []
    for found in numbers.sweeps:
        sweep, words = found.sweep, KNOB_WORDS[found.knob]
        lines += [f"**Against the {words}**: mean maximum imbalance [95% CI]; its ratio to "
                  "the limit at that value.", ""]
        lines += table(["arm", *(_value(v) for v in sweep.values)], (
            [arm] + [f"{mean_ci(points[v][1], 'max_imbalance')}; "
                     f"{ratio(sweep.closeness[arm][v]['max_imbalance'])}x" if v in points
                     else "" for v in sweep.values]
            for arm, points in sweep.points.items()))
        lines += table(["the limit", *(_value(v) for v in sweep.values)], [[
            "mean maximum imbalance", *(f"{sweep.floor[v]['max_imbalance']:.1f}"
                                        for v in sweep.values)]])
    return lines


def _who_wins(winner: Winner) -> str:
    comparison = winner.comparison
    if comparison is None:
        return f"{winner.best} alone ran"
    difference = comparison.difference
    if difference is None:
        return f"{winner.best} lowest; fewer than 2 paired trials against {comparison.second}"
    return {"lower": f"**{winner.best}**, lower than {comparison.second}",
            "higher": f"**{comparison.second}** on the trials that pair (lower than "
                      f"{winner.best})",
            "": f"{winner.best} and {comparison.second}, not told apart"}[difference.verdict]


def _winners(numbers: TimeNumbers) -> list[str]:
    rows = []
    for found in numbers.sweeps:
        for winner in found.winners:
            d = winner.comparison.difference if winner.comparison else None
            rows.append([KNOB_WORDS[found.knob].split(" (")[0], _value(winner.value),
                         winner.trials, _who_wins(winner), f"{winner.best_mean:.1f}",
                         f"{d.mean:+.1f}" if d else "", interval(d) if d else "",
                         verdict(d)])
    if not rows:
        return []
    return ["### Who wins under which budget", "",
            "At each value of each knob, the arm with the lowest mean maximum imbalance "
            "against the next lowest, over the same trials (a paired difference: the "
            "lowest minus the next, with its 95% interval; over every trial, and per fault "
            "class where the campaign has more than one). Where the interval holds 0 the "
            "two are not told apart.", ""] + table(
        ("knob", "value", "trials", "who wins", "lowest mean", "difference", "interval",
         "verdict"), rows)


def _compute(directory: Path, numbers: TimeNumbers) -> list[str]:
    if not numbers.compute:
        return []
    figures.compute_figure(directory / "fig_compute.png", numbers.compute)
    dt, period = numbers.compute_at
    rows = sorted(numbers.compute, key=lambda p: (p.controller, p.evaluations))
    return ["### Score against compute", "", "![compute](fig_compute.png)", "",
            f"Every lockstep condition at plant_dt {dt:g} and a control period of {period:g} "
            "that delays no command and charges no compute (so that compute buys search and "
            "costs nothing else): its mean maximum imbalance over the limit for the same "
            "trials against the model evaluations it spent a decision. A line joins each "
            "controller's Pareto front: the points no other of its points beats at as "
            "little compute.", ""] + table(
        ("condition", "model evaluations a decision", "decision ms", "times the limit",
         "on the front"),
        ([p.label, f"{p.evaluations:.1f}", f"{p.decision_ms:.3f}", ratio(p.score),
          "yes" if p.front else ""] for p in rows))


def _delay(mean: float, low: float, high: float) -> str:
    """A mean delay with its 95% interval, cut at 0 (``0*``) as the imbalances' are."""
    if low != low:
        return f"{mean:.3f}"
    return f"{mean:.3f} [{'0*' if low < 0 else f'{low:.3f}'}, {high:.3f}]"


def _answer(numbers: TimeNumbers) -> list[str]:
    """The paper's question in words, knob by knob, over all the trials."""
    said = []
    for found in numbers.sweeps:
        words = []
        for winner in (w for w in found.winners if w.trials == "all"):
            compared = winner.comparison
            d = compared.difference if compared else None
            at = f"at {_value(winner.value)}"
            if compared and d is not None and d.verdict == "lower":
                words.append(f"{at} {winner.best} is lowest (below {compared.second})")
            elif compared and d is not None and d.verdict == "":
                words.append(f"{at} {winner.best} and {compared.second} are not told apart")
            else:
                words.append(f"{at} {winner.best} is lowest (not compared)")
        said.append(f"against the {KNOB_WORDS[found.knob].split(' (')[0]}, " + "; ".join(words))
    if not said:
        return []
    return ["**Answer.** Which controller wins under which budget of time and compute, by "
            "its mean maximum imbalance and a paired difference with the next: "
            + ". ".join(s[0].upper() + s[1:] for s in said) + ".", ""]


def _realtime(numbers: TimeNumbers) -> list[str]:
    if not numbers.realtime:
        return []
    return ["### Realtime: how late the commands applied", "",
            "The plant on the wall clock (`mode: realtime`, `rate` simulated seconds a wall "
            "second): a command applies at the first substep after it arrives, so the "
            "delay from its measurement to its application is what the controller's "
            "compute and DDS cost, as the plant recorded it on `/fuel/applied`.", ""] + table(
        ("condition", "rate", "control period", "trials", "mean applied delay (s) [95% CI]",
         "longest (s)", "missed deadlines a trial", "decision ms"),
        ([r.label, f"{r.rate:g}", f"{r.period:g}", str(r.trials),
          _delay(*r.delay),
          f"{r.worst:.3f}", f"{r.missed:.2f}", f"{r.decision_ms:.3f}"]
         for r in numbers.realtime))


def section(directory: Path, numbers: TimeNumbers) -> list[str]:
    """The section, its figures drawn into ``directory``."""
    lines = ["## Time and compute", "",
             "The paper's controllers decide in no time and the plant's step is their "
             "control period; here some conditions take another period, delay their "
             "commands, charge their compute as simulated time or bound it (docs/time.md). "
             "Each is against the limit at its period: the lowest imbalance any valve "
             "sequence held for a period reaches on the noiseless model."
             + (f" Every condition here has {numbers.shared}, which the arms' labels "
                "leave out." if numbers.shared else ""), ""]
    if numbers.sweeps:
        figures.time_figure(directory / "fig_time.png",
                            [(KNOB_WORDS[s.knob], s.sweep) for s in numbers.sweeps])
        lines += ["![time](fig_time.png)", ""] + _sweep_tables(numbers)
    return (lines + _answer(numbers) + _winners(numbers) + _compute(directory, numbers)
            + _realtime(numbers))
