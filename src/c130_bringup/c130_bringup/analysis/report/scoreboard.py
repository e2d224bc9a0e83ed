"""The report's section "Scoreboard": a row per condition and fault family, in three
tables (control and what a decision cost; diagnosis and what it cost; prognosis), each
number with its 95% interval, the families none of the campaign's trials fall in named.

Renders ``analysis.scoreboard.Scoreboard``; ``document`` puts it in the report.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence

from c130_bringup.analysis.comparisons import Difference
from c130_bringup.analysis.labels import FAMILIES
from c130_bringup.analysis.report.tables import RESPONSE_NOTE, table
from c130_bringup.analysis.scoreboard import (
    PROGNOSIS,
    Estimate,
    Score,
    Scoreboard,
    predicted_by,
    told_by,
)
from c130_bringup.analysis.summary import bounded

INTRODUCTION = (
    "How each condition did on each family of faults: its control (how far out of balance "
    "the fuel got, and how much was left in the tanks), its diagnosis (what its controller "
    "was told of the fault, and when), its prognosis (how well the trial's end was "
    "predicted, where a prognoser ran), and what each cost. A row is one condition (a "
    "controller, who told it the fault, who predicted, at one noise level; one the "
    "campaign repeats is one row, as its trials are the same again) on one family of "
    "trials. The families: *no fault*; *leaks*, *pumps* (failed or degraded), *valves* "
    "and *sensors*, for a trial with one fault that strikes at once; *double faults*, for "
    "two faults or more; *growing faults*, for a trial with any fault that grows (a "
    "ramp), whatever else it holds. So each trial is in one family. Every number is over "
    "the row's counted trials, with its 95% interval in brackets: Student's t for a mean, "
    "Wilson's for a rate (a share of trials), which stays between 0% and 100%; `-` where "
    "nothing was measured. `scoreboard.csv` holds the same rows at full precision, each "
    "number a mean or a share of a column of `trials.csv`; docs/campaigns.md says how to "
    "put a controller, a diagnoser or a prognoser of your own on it.")
CONTROL = (
    "**Control.** The limit is the best any valve sequence achieves on the same trials "
    "(`best_achievable`): */ limit* is the mean over it (1.00 is the best possible; - "
    "where the limit is 0). *Against the lowest*: the row's maximum imbalance minus that "
    "of the row with the lowest mean in its family at its noise level, paired over the "
    "same trials (the same faults and noise draws), with its 95% interval; where the "
    "interval holds 0, the two cannot be told apart. *Decision ms*: the controller's time "
    "to decide, a step, in milliseconds by its own account.")
DIAGNOSIS = (
    "**Diagnosis**, of the conditions not told the truth on time by the oracle (the fault "
    "injector), with the diagnostic competitions' definitions: *detected*, the share of "
    "faulty trials in which a fault was named at all; *false alarms*, the share of trials "
    "in which one was named before any fault struck; *isolated*, the share whose last "
    "diagnosis names the true faults and their components (no fault, for a fault-free "
    "trial; a failed pump and a degraded one are one mode, as leaks of any size are). The "
    "delays count measurement steps from the fault's onset: to its first detection (over "
    "the trials detected without a false alarm), and to the diagnosis's last change (over "
    "the trials isolated). *Grown when found*: how far the fault had grown at its "
    "detection (model.md's phi, over the same trials as the detection delay; 1.00 for "
    "faults that strike at once, below 0.50 for a ramp found before half its size). "
    "*Diagnosis ms*: what the diagnoser's decisions cost a step, where it says.")
PROGNOSIS_TEXT = (
    "**Prognosis** of the trial's end (model.md, \"Wear\"): *alpha-lambda 10%* (*20%*), "
    "the share of trials whose predicted remaining time, halfway from the first "
    "prediction to the end, is within 10% (20%) of the true remaining time; *relative "
    "accuracy* there, 1 minus the error over the true remaining time (1 is exact); "
    "*horizon*, how long before the end its predictions come within bounds and stay "
    "there; *prognosis ms*, the wall ms a prediction took (a prognoser of yours says "
    "none).")
NO_PROGNOSIS = (
    "**Prognosis**: no trial of this campaign has one (a condition's `prognoser:`; "
    "`trials.csv`'s `prognosis_ra`, `alpha_lambda_10`, `alpha_lambda_20` and "
    "`prognostic_horizon`), so none is measured: those columns of `scoreboard.csv` are "
    "empty.")
NO_DIAGNOSIS = (
    "**Diagnosis**: every condition was told the truth on time by the oracle (the fault "
    "injector), so no diagnosis was put to the test here; `scoreboard.csv` holds the "
    "oracle's rows.")
CUT = ("`0*`: an interval Student's t put below 0, which the quantity cannot be, cut at 0 "
       "(`scoreboard.csv` keeps Student's bounds).")


def _mean(estimate: Estimate, digits: int, cut: list[bool], signed: bool = False) -> str:
    """A mean with its interval; one of a quantity that cannot be negative is cut at 0
    (``0*``, noted in ``cut``), one that can (``signed``) is not."""
    mean, low, high = estimate
    if mean != mean:
        return "-"
    if low != low:
        return f"{mean:.{digits}f}"
    if not signed:
        mean, low, high, below = bounded(mean, low, high)
        if below:
            cut.append(True)
            return f"{mean:.{digits}f} [0*, {high:.{digits}f}]"
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def _rate(estimate: Estimate) -> str:
    share, low, high = estimate
    return "-" if share != share else f"{share:.0%} [{low:.0%}, {high:.0%}]"


def _against(score: Score) -> str:
    """The paired difference from the lowest row, as a cell."""
    d: Difference | None = score.difference
    if not score.compared_with:
        return "-"
    if score.compared_with == score.condition.name:
        return "lowest"
    if d is None:
        return "fewer than 2 paired trials"
    if d.identical:
        return f"{d.mean:+.1f} (deterministic)"
    if d.constant:
        return f"{d.mean:+.1f} (in every pair)"
    return f"{d.mean:+.1f} [{d.low:+.1f}, {d.high:+.1f}]"


def _by_plant(score: Score) -> bool:
    """Its controller reports no decisions of its own (a node of the user's): its cost is
    the plant's response time."""
    own = score.scores["mean_decision_ms"][0]
    return bool(score.trials) and own != own


def _decision(score: Score, cut: list[bool]) -> str:
    if _by_plant(score):
        return _mean(score.scores["mean_response_ms"], 3, cut) + " *(response)*"
    return _mean(score.scores["mean_decision_ms"], 3, cut)


def _who(score: Score, prognoser: bool) -> list[str]:
    """The cells that say which row it is."""
    c = score.condition
    counted = str(len(score.trials)) + (f" ({score.left_out} left out)" if score.left_out
                                         else "")
    sigma = f"{c.noise:g}" + ("" if c.noise_mode == "sensor" else f" ({c.noise_mode})")
    return [score.family, sigma, c.label, told_by(c), *([predicted_by(c)] if prognoser else []),
            counted]


def _header(prognoser: bool, *rest: str) -> tuple[str, ...]:
    return ("family", "sigma", "controller", "told by", *(["prognoser"] if prognoser else []),
            "trials", *rest)


def _rows(scores: Sequence[Score], cells: Callable[[Score], list[str]],
          prognoser: bool) -> list[list[str]]:
    return [_who(s, prognoser) + cells(s) for s in scores]


def section(numbers: Scoreboard) -> list[str]:
    # by family, then noise (sensor noise first), each in the campaign's order: the rows
    # one compares together
    ordered = sorted(numbers.scores, key=lambda s: (
        FAMILIES.index(s.family), s.condition.noise_mode != "sensor", s.condition.noise_mode,
        s.condition.noise))
    prognoser = any(predicted_by(s.condition) != "none" for s in ordered)
    cut: list[bool] = []
    lines = ["## Scoreboard", "", INTRODUCTION, ""]
    if numbers.absent:
        lines += [f"No trial of this campaign is in the famil"
                  f"{'y' if len(numbers.absent) == 1 else 'ies'} " + ", ".join(numbers.absent)
                  + ": no rows there.", ""]
    lines += [CONTROL, ""] + table(
        _header(prognoser, "max imbalance", "/ limit", "total imbalance", "/ limit",
                "stranded fuel", "decision ms", "against the lowest"),
        _rows(ordered, lambda s: [
            _mean(s.scores["max_imbalance"], 1, cut), _mean(s.scores["max_imbalance_ratio"], 2, cut),
            _mean(s.scores["total_imbalance"], 1, cut),
            _mean(s.scores["total_imbalance_ratio"], 2, cut),
            _mean(s.scores["stranded_fuel"], 1, cut), _decision(s, cut), _against(s)],
            prognoser))
    if any(map(_by_plant, ordered)):
        lines += [RESPONSE_NOTE, ""]
    tested = [s for s in ordered if not s.by_the_oracle]
    if tested:
        lines += [DIAGNOSIS, ""] + table(
            _header(prognoser, "detected", "false alarms", "isolated", "detection delay",
                    "isolation delay", "grown when found", "diagnosis ms"),
            _rows(tested, lambda s: [
                _rate(s.scores["detection_rate"]), _rate(s.scores["false_alarm_rate"]),
                _rate(s.scores["isolation_rate"]),
                _mean(s.scores["detection_delay_steps"], 1, cut),
                _mean(s.scores["isolation_delay_steps"], 1, cut),
                _mean(s.scores["detection_fraction"], 2, cut),
                _mean(s.scores["diagnosis_ms"], 3, cut)], prognoser))
    else:
        lines += [NO_DIAGNOSIS, ""]
    predicted = [s for s in ordered if any(s.scores[p][0] == s.scores[p][0] for p in PROGNOSIS)]
    if predicted:
        lines += [PROGNOSIS_TEXT, ""] + table(
            _header(True, "alpha-lambda 10%", "alpha-lambda 20%", "relative accuracy",
                    "horizon", "prognosis ms"),
            _rows(predicted, lambda s: [
                _rate(s.scores["alpha_lambda_10_rate"]), _rate(s.scores["alpha_lambda_20_rate"]),
                _mean(s.scores["prognosis_ra"], 2, cut, signed=True),
                _mean(s.scores["prognostic_horizon"], 1, cut),
                _mean(s.scores["prognosis_ms"], 3, cut)], True))
    else:
        lines += [NO_PROGNOSIS, ""]
    return lines + ([CUT, ""] if cut else [])
