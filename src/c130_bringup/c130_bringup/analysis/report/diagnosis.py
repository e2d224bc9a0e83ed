"""The report's section "Diagnosis": what the sensors can tell apart, how the diagnoser
did per true fault and noise, its confusion and its threshold's trade-off, what each
controller makes of its diagnoses, and what it cost.

Renders ``analysis.diagnosis.DiagnosisNumbers``; ``document`` puts it in the report.
"""
from __future__ import annotations

from pathlib import Path

from c130_bringup.analysis.diagnosis import TOLD_BY, Detection, DiagnosisNumbers
from c130_bringup.analysis.report import figures
from c130_bringup.analysis.report.tables import mean_interval, table

INTRODUCTION = ("The controllers told what a diagnoser finds in the data (`diagnosis: "
                "diagnoser`: ours, or one of yours by `diagnoser_command`, each apart), beside "
                "the oracle (the fault injector tells the truth) and no diagnosis at all. Per "
                "trial, with the diagnostic competitions' definitions: "
                "detected (a fault named, in a faulty trial), the delay from the true onset to "
                "the first fault named (steps), isolated (the last diagnosis names the true "
                "kinds and components), false alarms (a fault named in a fault-free trial or "
                "before the onset).")


def _share(value: float | None) -> str:
    return "-" if value is None else f"{value:.0%}"


def _isolability(numbers: DiagnosisNumbers) -> list[str]:
    return ["**What the sensors can tell apart** (from the model, noiseless, every fault from "
            "the start: the first step at which it changes a measurement, over its six "
            "components, under three ways of flying the valves; `isolability.py`; the rows "
            "of `pump_degraded` and of a `ramp` are faults of wear, which the diagnoser's "
            "bank does not try yet)", ""] + table(
        ("fault", *numbers.policies, "reads the same as, always"),
        ([kind, *(steps[p] for p in numbers.policies), same or "-"]
         for kind, steps, same in numbers.isolability))


def _detection_row(row: Detection) -> list[str]:
    delays = (["-", "-"] if row.median_delay is None or row.delay_90 is None
              else [f"{row.median_delay:g}", f"{row.delay_90:g}"])
    return [row.diagnoser, row.kinds, f"{row.sigma:g}", str(row.trials), _share(row.detected),
            *delays, _share(row.isolated), f"{row.false_alarms} of {row.trials}"]


def _outcomes(numbers: DiagnosisNumbers) -> list[str]:
    return ["**What each controller makes of it** (mean maximum imbalance [95% CI], on the "
            "trials all three arms counted; a row per diagnoser)", ""] + table(
        ("controller", "diagnoser", "sigma", "trials", "no diagnosis", "diagnoser", "oracle",
         "diagnoser / oracle"),
        ([row.arm, row.diagnoser, f"{row.sigma:g}", str(row.trials),
          *(mean_interval(*m) if (m := row.means.get(name)) else "" for name in TOLD_BY),
          "" if row.ratio is None else f"{row.ratio:.2f}"]
         for row in numbers.outcomes))


def _costs(numbers: DiagnosisNumbers) -> list[str]:
    said = [f"{name}'s, {cost[0]:.3f} ms and {cost[1]:.0f} model evaluations a step"
            if cost is not None else f"{name} reports none" for name, cost in numbers.costs.items()]
    return ["What a diagnosis cost (mean over its conditions, counted as a controller's "
            "is): " + "; ".join(said) + ".", ""]


def section(directory: Path, numbers: DiagnosisNumbers) -> list[str]:
    """The section, its figures drawn into ``directory``."""
    lines = ["## Diagnosis", "", INTRODUCTION, ""] + _isolability(numbers)
    lines += ["**Each diagnoser, per true fault and noise**", ""] + table(
        ("diagnoser", "true fault", "sigma", "trials", "detected", "median delay", "90% delay",
         "isolated", "false alarms"), map(_detection_row, numbers.detections))
    figures.confusion_figure(directory / "fig_confusion.png", numbers.confusion)
    lines += ["![confusion](fig_confusion.png)", ""]
    if numbers.trade_off:
        figures.trade_off_figure(directory / "fig_threshold.png", numbers.trade_off)
        lines += ["![threshold](fig_threshold.png)", "",
                  "The trade-off is our diagnoser replayed at each threshold over the recorded "
                  "measurements of one condition it told per noise level (open loop).", ""]
    return lines + _outcomes(numbers) + _costs(numbers)
