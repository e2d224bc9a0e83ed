"""How the report writes what evaluation computed: markdown tables, a mean with its
interval, a ratio, a difference and its verdict, a findings table, the reasons trials
were left out.

Formatting only (rounding included: the CSVs hold the full precision); the report's
section modules import it.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence

from c130_bringup.analysis.comparisons import Comparison, Difference
from c130_bringup.analysis.results import LeftOut, Summary


def table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    """A markdown table, then a blank line."""
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(row) + " |" for row in rows), ""]


def mean_ci(row: Summary, metric: str) -> str:
    """A summary row's mean of ``metric`` with its 95% interval."""
    if row[f"{metric}_mean"] != row[f"{metric}_mean"]:
        return "no trial counted"
    return (f"{row[f'{metric}_mean']:.1f} [{row[f'{metric}_ci_low']:.1f}, "
            f"{row[f'{metric}_ci_high']:.1f}]")


def ratio(value: float | None, none: str = "-") -> str:
    """A ratio to the limit; ``none`` where there is none (the limit is 0)."""
    return none if value is None else f"{value:.2f}"


def interval(difference: Difference) -> str:
    """The 95% interval and the trials it is over; a comparison of trials that did not
    vary says so instead of giving an interval of no width."""
    counts = " and ".join(map(str, dict.fromkeys(difference.trials)))  # "3", "2 and 10"
    trials = f"{counts} paired trials" if difference.paired else f"{counts} trials"
    if difference.identical:
        return f"deterministic: {counts} identical trials"
    if difference.constant:
        return f"the same difference in all {trials}"
    if difference.low != difference.low:
        return f"no interval over {trials}"
    return f"[{difference.low:+.1f}, {difference.high:+.1f}], {trials}"


def verdict(difference: Difference | None) -> str:
    if difference is None:
        return "not compared"
    return difference.verdict or "no difference found"


def findings(comparisons: Iterable[Comparison]) -> list[str]:
    """A findings table: what is compared, the difference, its interval, the verdict."""
    rows = []
    for c in comparisons:
        d = c.difference
        rows.append([f"{c.subject}: {c.first} - {c.second}",
                     f"{d.mean:+.1f}" if d else "", interval(d) if d else
                     "fewer than 2 paired trials", verdict(d)])
    return table(("comparison", "difference", "interval", "verdict"), rows)


def left_out(entries: Sequence[LeftOut]) -> str:
    """Why trials were left out: each reason once, with the classes it covers."""
    return "; ".join(f"{e.reason}: {e.trials}, on {', '.join(e.classes)}" for e in entries)
