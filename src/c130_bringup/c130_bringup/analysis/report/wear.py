"""The report's section "Wear": the same faults abrupt and growing, the paper's claim
that RL degrades more gracefully than MPC answered in words with paired intervals, each
arm's maximum imbalance by ramp against the limit, its degradation slope, and its
prognoses by ramp (of the end and of the threshold crossing, at every lambda).

Renders ``analysis.wear.WearNumbers``; ``document`` puts it in the report.
"""
from __future__ import annotations

from collections.abc import Sequence

from c130_bringup.analysis.comparisons import Difference
from c130_bringup.analysis.report.tables import interval, mean_interval, plural, table
from c130_bringup.analysis.results import EvaluatedCondition
from c130_bringup.analysis.scoreboard import Estimate, told_by
from c130_bringup.analysis.wear import AtRamp, Graceful, Slope, WearNumbers

INTRODUCTION = (
    "The same faults struck at once (ramp 0) and grown over a ramp of T seconds (`ramp=T`: "
    "from nothing at the onset to the full size at onset + T; model.md, \"Wear\"). The "
    "paper's conclusion prefers RL \"in situations when the system degrades over time\"; "
    "asked here as: does RL's maximum imbalance fall faster (or rise more slowly) than "
    "MPC's as the same faults grow more slowly? Each controller's *degradation slope* is "
    "the change of its maximum imbalance per second of ramp: a least-squares line through "
    "each fault's trials at every ramp, averaged over the faults with Student's 95% "
    "interval (so the interval says how much the slope varies from fault to fault). The "
    "limit's slope (what the best any valve sequence can do makes of the same faults) is "
    "beside it. RL against MPC is paired fault by fault over the same trials (trial k of "
    "every condition has the same scenario and plant seed). A fault abrupt and grown are "
    "different trials, paired by their fault alone: with sensor noise their noise draws "
    "differ.")
CONTROL = (
    "**By ramp.** The mean maximum imbalance with its 95% interval, over the limit for the "
    "same trials (*/ limit*, 1.00 the best possible; - where the limit is 0), and the "
    "trials' difference from the same faults abrupt (*growing - abrupt*), paired fault by "
    "fault.")
SLOPES = (
    "**Degradation slopes**, in maximum imbalance per second of ramp (negative: a slower "
    "fault costs less), over the faults (*units*) counted at two ramps or more.")
PROGNOSIS = (
    "**Prognosis by ramp.** The alpha-lambda test (model.md: the prediction made at "
    "lambda of the way from the first prediction to the event is within alpha of the true "
    "remaining time) at lambda 0.25, 0.5 and 0.75, as trials passed of those with a "
    "prediction before the event; and the mean relative accuracy there (1 is exact). Of "
    "the trial's end (*end*), and of the first threshold crossing of a fault that grows "
    "(*crossing*: a leak's drain reaching 1/8, a pump's capacity or a valve's coefficient "
    "falling to 0.5; a fault that strikes at once has crossed at its onset, before any "
    "prediction, so it has none).")


def _sigma(condition: EvaluatedCondition) -> str:
    return f"{condition.noise:g}" + ("" if condition.noise_mode == "sensor"
                                     else f" ({condition.noise_mode})")


def _ratio(estimate: Estimate) -> str:
    value, low, high = estimate
    if value != value:
        return "-"
    if low != low:
        return f"{value:.2f}"
    return f"{value:.2f} [{'0*' if low < 0 else f'{low:.2f}'}, {high:.2f}]"


def _signed(d: Difference | None, digits: int = 1) -> str:
    """A paired difference as a cell."""
    if d is None:
        return "-"
    if d.identical:
        return f"{d.mean:+.{digits}f} (deterministic)"
    if d.constant:
        return f"{d.mean:+.{digits}f} (in every pair)"
    if d.low != d.low:
        return f"{d.mean:+.{digits}f}"
    return f"{d.mean:+.{digits}f} [{d.low:+.{digits}f}, {d.high:+.{digits}f}]"


def _slope(s: Slope | None) -> str:
    if s is None:
        return "-"
    if s.low != s.low:
        return f"{s.mean:+.2f}"
    return f"{s.mean:+.2f} [{s.low:+.2f}, {s.high:+.2f}]"


def _passes(at: AtRamp, names: Sequence[str]) -> str:
    cells = [f"{at.passes[n].passed}/{at.passes[n].tried}" if n in at.passes else "-"
             for n in names]
    return " · ".join(cells)


def _accuracies(at: AtRamp, names: Sequence[str]) -> str:
    return " · ".join(f"{at.accuracy[n][0]:.2f}" if n in at.accuracy else "-" for n in names)


def _lambdas(event: str, alpha: str) -> list[str]:
    return [f"{event}alpha_lambda_{alpha}{suffix}" for suffix in ("_l25", "", "_l75")]


def verdict(d: Difference | None) -> str:
    """What a learned controller's slope minus MPC's says of the paper's claim."""
    if d is None:
        return "not compared (fewer than 2 faults paired)"
    if d.high < 0:
        return "RL degrades more gracefully"
    if d.low > 0:
        return "RL degrades less gracefully"
    return "no difference found"


def _sentence(g: Graceful) -> str:
    learned, mpc = g.learned.condition, g.model_based.condition
    where = f"At sigma {learned.noise:g}, told by {told_by(learned)}"
    d = g.slopes
    if d is None or g.learned.slope is None or g.model_based.slope is None:
        return (f"{where}: {learned.label} and {mpc.label} are not compared (fewer than "
                "2 faults counted at two ramps by both).")
    (short, at_short), (long, at_long) = g.shortest, g.longest
    return (f"{where}: {learned.label}'s slope is {g.learned.slope.mean:+.2f} a second "
            f"of ramp, {mpc.label}'s {g.model_based.slope.mean:+.2f}; the difference is "
            f"{d.mean:+.2f} ({interval(d).replace('paired trials', 'faults paired')}): "
            f"{verdict(d)}. {learned.label} minus {mpc.label} is "
            f"{_signed(at_short)} at ramp {short:g} and {_signed(at_long)} at ramp {long:g}.")


def _answer(numbers: WearNumbers) -> list[str]:
    found = [g for g in numbers.comparisons if g.slopes is not None]
    if not numbers.comparisons:
        return ["**The claim** is not put to the test: no learned controller and MPC ran "
                "at one noise level told by one source.", ""]
    counts = {word: sum(verdict(g.slopes) == word for g in found) for word in (
        "RL degrades more gracefully", "RL degrades less gracefully", "no difference found")}
    at_end = [g.longest[1].verdict for g in found if g.longest[1] is not None]
    lines = [f"**The claim.** Of {plural(len(numbers.comparisons), 'comparison')} of a "
             "learned controller with MPC at one noise level and diagnosis source, "
             f"{len(found)} could be made: in {counts['RL degrades more gracefully']} RL's "
             "slope is below MPC's by a paired interval that excludes 0 (RL degrades more "
             f"gracefully), in {counts['RL degrades less gracefully']} above it, and in "
             f"{counts['no difference found']} the interval holds 0. At the longest ramp "
             f"({numbers.ramps[-1]:g} s) RL's maximum imbalance is below MPC's on the same "
             f"trials in {at_end.count('lower')} of them and above in "
             f"{at_end.count('higher')}. A slope that falls faster where RL starts "
             "higher narrows the gap without closing it: the differences at the shortest "
             "and the longest ramp say which.", ""]
    return lines + [f"- {_sentence(g)}" for g in numbers.comparisons] + [""]


def section(numbers: WearNumbers) -> list[str]:
    arms = sorted(numbers.arms, key=lambda a: (a.condition.noise_mode != "sensor",
                                               a.condition.noise_mode, a.condition.noise,
                                               told_by(a.condition)))
    lines = ["## Wear: faults that grow", "", INTRODUCTION, ""] + _answer(numbers)
    lines += ["Comparisons, learned controller minus MPC, on the same trials:", ""] + table(
        ("sigma", "told by", "comparison", "slope difference (per s of ramp)", "faults",
         f"at ramp {numbers.ramps[0]:g}", f"at ramp {numbers.ramps[-1]:g}", "verdict"),
        ([_sigma(g.learned.condition), told_by(g.learned.condition),
          f"{g.learned.condition.label} - {g.model_based.condition.label}",
          _signed(g.slopes, 2), str(g.slopes.trials[0]) if g.slopes else "0",
          _signed(g.shortest[1]), _signed(g.longest[1]), verdict(g.slopes)]
         for g in numbers.comparisons))
    lines += [CONTROL, ""] + table(
        ("sigma", "controller", "told by", "ramp", "trials", "max imbalance", "/ limit",
         "growing - abrupt"),
        ([_sigma(a.condition), a.condition.label, told_by(a.condition), f"{at.ramp:g}",
          str(len(at.trials)) + (f" ({at.left_out} left out)" if at.left_out else ""),
          mean_interval(*at.max_imbalance), _ratio(at.ratio), _signed(at.against_abrupt)]
         for a in arms for at in a.ramps))
    lines += [SLOPES, ""] + table(
        ("sigma", "controller", "told by", "slope", "units", "the limit's slope"),
        ([_sigma(a.condition), a.condition.label, told_by(a.condition),
          _slope(a.slope), str(a.slope.units) if a.slope else "0",
          f"{a.slope.limit:+.2f}" if a.slope else "-"] for a in arms))
    if any(a.slope is None for a in arms):
        lines += ["An arm without a slope counted no fault at two ramps: why its trials "
                  "were left out is in the last table (neural RL, trained on the paper's "
                  "abrupt leaks, refuses every other fault it is told of).", ""]
    if numbers.prognosed:
        lines += [PROGNOSIS, ""] + table(
            ("sigma", "controller", "told by", "ramp", "end: alpha 10% at lambda .25 · .5 "
             "· .75", "end: alpha 20%", "end: accuracy", "crossing: alpha 10%",
             "crossing: alpha 20%", "crossing: accuracy"),
            ([_sigma(a.condition), a.condition.label, told_by(a.condition),
              f"{at.ramp:g}", _passes(at, _lambdas("", "10")), _passes(at, _lambdas("", "20")),
              _accuracies(at, ["prognosis_ra_l25", "prognosis_ra", "prognosis_ra_l75"]),
              _passes(at, _lambdas("crossing_", "10")),
              _passes(at, _lambdas("crossing_", "20")),
              _accuracies(at, ["crossing_prognosis_ra_l25", "crossing_prognosis_ra",
                               "crossing_prognosis_ra_l75"])]
             for a in arms for at in a.ramps if at.passes))
    return lines
