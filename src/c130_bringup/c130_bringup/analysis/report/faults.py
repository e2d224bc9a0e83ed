"""The report's section "Faults beyond leaks": per fault class and arm, both imbalances
and the stranded fuel against the limit, what a wrong magnitude and a faulty sensor
cost, and the findings: one sentence of answer over a table of differences.

Renders ``analysis.faults.FaultNumbers``; ``document`` puts it in the report.
"""
from __future__ import annotations

from c130_bringup.analysis.comparisons import Comparison
from c130_bringup.analysis.faults import ClassCell, FaultNumbers, Findings
from c130_bringup.analysis.limits import WIDE_BEAM
from c130_bringup.analysis.report.tables import findings, ratio, table

#: (metric, what its tables are of)
TABLES = (("max", "maximum imbalance (ratio to the limit)"),
          ("total", "total imbalance (ratio to the limit)"),
          ("stranded", "stranded fuel (left at the end)"))
METHOD = ("Each row is a difference in maximum imbalance at sigma = {sigma:g}, first minus "
          "second, with its 95% interval: paired over the same trials where both sides ran "
          "them (two arms, or two diagnoses of one arm), Welch's over different trials for a "
          "sensor fault against the same class without it, both told the truth; where the "
          "interval holds 0, no difference is found.")


def _introduction(numbers: FaultNumbers) -> str:
    inexact = numbers.inexact
    return ("The fault classes of this campaign (model.md, \"Faults beyond leaks\"): "
            + ", ".join(numbers.classes) + "; every arm told the true scenario by the oracle "
            "(the fault injector) unless a table says otherwise (a diagnoser's arms are the "
            "diagnosis section's). A cell is the mean over the class's counted "
            "trials, with its ratio to the limit for the same trials (1.00 is the limit; - "
            "where the limit is 0); *refused* where the controller refuses the class. "
            "The limit's maximum is exact where its lower bound meets it"
            + (f"; for {', '.join(inexact)} it is the best a beam of {WIDE_BEAM} found (an "
               "achievable sequence: the true limit may be lower, the ratios higher)"
               if inexact else "") + ".")


def _cell(found: ClassCell | None, metric: str) -> str:
    if found is None:
        return ""
    if not found.counted:
        return "refused" if found.refused else "no trial counted"
    if metric == "stranded":
        return f"{found.stranded_fuel:.1f}"
    if metric == "max":
        return f"{found.max_imbalance:.1f} ({ratio(found.max_ratio)})"
    return f"{found.total_imbalance:.1f} ({ratio(found.total_ratio)})"


def _class_tables(numbers: FaultNumbers) -> list[str]:
    lines: list[str] = []
    for sigma in numbers.sigmas:
        present = [a for a in numbers.arms if (sigma, -1, a) in numbers.cells]
        if not present:
            continue
        sizes = "/".join(map(str, numbers.sizes[sigma]))
        ending = "" if numbers.sizes[sigma] == [1] else "s"
        for metric, what in TABLES:
            lines += [f"**Sigma = {sigma:g}, the true diagnosis: {what}** ({sizes} trial"
                      f"{ending} per class)", ""]
            lines += table(("fault class", *present), (
                [label, *(_cell(numbers.cells[(sigma, -1, a)].get(label), metric)
                          for a in present)] for label in numbers.classes))
    return lines


def _change(before: ClassCell | None, after: ClassCell | None) -> str:
    """``before -> after`` in mean maximum imbalance, where both counted trials."""
    if before is None or after is None or not before.counted or not after.counted:
        return ""
    return f"{before.max_imbalance:.1f} -> {after.max_imbalance:.1f}"


def _wrong_magnitude(numbers: FaultNumbers) -> list[str]:
    if not numbers.sized or not numbers.told_nominal:
        return []
    cells = numbers.cells
    return ["**A wrong magnitude** (mean maximum imbalance: the true diagnosis -> the "
            "nominal one, the right faults with their default magnitudes)", ""] + table(
        ("fault class", "sigma", *numbers.told_nominal),
        ([label, f"{sigma:g}", *(_change(cells.get((sigma, -1, a), {}).get(label),
                                         cells.get((sigma, "nominal", a), {}).get(label))
                                 for a in numbers.told_nominal)]
         for label in numbers.sized for sigma in numbers.sigmas))


def _sensor_costs(numbers: FaultNumbers) -> list[str]:
    if not numbers.sensed:
        return []
    cells = numbers.cells
    return ["**What a faulty sensor costs** (mean maximum imbalance: the same class "
            "without the sensor fault -> with it; the true diagnosis)", ""] + table(
        ("fault class", "sigma", *numbers.arms),
        ([label, f"{sigma:g}", *(_change(cells.get((sigma, -1, a), {}).get(twin),
                                         cells.get((sigma, -1, a), {}).get(label))
                                 for a in numbers.arms)]
         for label, twin in numbers.sensed.items() for sigma in numbers.sigmas))


def _names(arms: list[str], last: str = "and") -> str:
    return ", ".join(arms[:-1]) + f" {last} {arms[-1]}" if len(arms) > 1 else arms[0]


def _mpc_clause(found: Findings) -> str:
    """How close N = 1 MPC comes to the limit, and who does best where it misses most."""
    parts = []
    if found.at_limit:
        parts.append(f"is within 5% of the limit on {', '.join(found.at_limit)}")
    if found.short:
        parts.append("falls short of it most on " + ", ".join(
            f"{label} ({times:.2f} times)" for times, label in found.short[:3]))
    if not parts:
        return ""
    clause = "N = 1 MPC " + " and ".join(parts)
    if found.lowest is not None:
        arm, cell = found.lowest
        clause += (f"; on {found.short[0][1]} the lowest mean is {arm}'s "
                   f"({cell.max_imbalance:.1f}, {ratio(cell.max_ratio)} times the limit of "
                   f"{cell.limit_max:.1f})")
    return clause


def _sensor_clause(found: Findings) -> str:
    """Whom a faulty sensor costs."""
    if not found.misled:
        return (f"a faulty sensor raises the maximum imbalance of none of "
                f"{_names(found.unmoved)}") if found.unmoved else ""
    return (f"a faulty sensor raises the maximum imbalance of {_names(found.misled)}"
            + (f", not that of {_names(found.unmoved, 'or')}" if found.unmoved else ""))


def _answer(found: Findings) -> str:
    clauses = [c for c in (_mpc_clause(found), _sensor_clause(found)) if c]
    if not clauses:
        return ""
    return f"**Findings.** At sigma = {found.sigma:g}, told the truth, " + "; ".join(clauses) + "."


def _findings(found: Findings) -> list[str]:
    answer = _answer(found)
    lines = [answer, ""] if answer else []
    if found.comparisons:
        lines += [METHOD.format(sigma=found.sigma), ""] + findings(found.comparisons)
    return lines


def _classes_by(comparisons: list[Comparison], verdict: str) -> str:
    """The subjects of the comparisons of ``verdict``, grouped by sigma: ``leak and
    pump_failure at sigma = 0, none at sigma = 0.05``."""
    by_sigma: dict[str, list[str]] = {}
    for c in comparisons:
        if c.difference is not None and c.difference.verdict == verdict:
            label, sigma = c.subject.rsplit(", ", 1)
            by_sigma.setdefault(sigma, []).append(label)
    return ", ".join(f"{_names(labels)} at {sigma}" for sigma, labels in by_sigma.items())


def _learner(numbers: FaultNumbers) -> list[str]:
    """Where neural RL (trained on every class) beats N = 1 MPC: one sentence over the
    paired differences."""
    comparisons = numbers.learner
    if not comparisons:
        return []
    first = comparisons[0]
    better, worse = _classes_by(comparisons, "lower"), _classes_by(comparisons, "higher")
    answer = (f"**Where a learner beats MPC.** Told the truth, {first.first} (trained on "
              f"every fault class) has a lower maximum imbalance than N = 1 {first.second} "
              f"on {better or 'no class'}" + (f", a higher one on {worse}" if worse else "")
              + "; elsewhere no difference is found.")
    return [answer, "", LEARNER_METHOD, ""] + findings(comparisons)


LEARNER_METHOD = ("Each row is neural RL's maximum imbalance minus N = 1 MPC's on one class, "
                  "paired over the same trials, with its 95% interval.")


def section(numbers: FaultNumbers) -> list[str]:
    return (["## Faults beyond leaks", "", _introduction(numbers), ""]
            + _class_tables(numbers) + _wrong_magnitude(numbers) + _sensor_costs(numbers)
            + _learner(numbers) + _findings(numbers.findings))
