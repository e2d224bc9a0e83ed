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
from c130_bringup.analysis.summary import bounded, decision_cost

#: What ``0*`` means, said once where it appears.
CUT_NOTE = ("An interval that reads `[0*, ...]` reached below 0 by Student's t, which an "
            "imbalance cannot: it is cut at 0 (`summary.csv` keeps Student's bounds).")
#: What a decision cost read from the plant means, said under the tables that give one.
RESPONSE_NOTE = ("*(response)*: the controller reports no decisions of its own (a node of "
                 "yours), so its cost is the plant's response time, measurement out to "
                 "command in, the middleware's delivery included.")


def table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    """A markdown table, then a blank line."""
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(row) + " |" for row in rows), ""]


def mean_interval(mean: float, low: float, high: float) -> str:
    """A mean of an imbalance with its 95% interval, cut at 0 (``0*``) where Student's t
    reaches below."""
    if mean != mean:
        return "no trial counted"
    if low != low:
        return f"{mean:.1f} (1 trial: no interval)"
    mean, low, high, cut = bounded(mean, low, high)
    return f"{mean:.1f} [{'0*' if cut else f'{low:.1f}'}, {high:.1f}]"


def mean_ci(row: Summary, metric: str) -> str:
    """A summary row's mean of ``metric`` with its 95% interval."""
    return mean_interval(row[f"{metric}_mean"], row[f"{metric}_ci_low"],
                         row[f"{metric}_ci_high"])


def decision_ms(row: Summary) -> str:
    """What a decision cost (``summary.decision_cost``), the plant's measure marked; '-'
    where nothing was measured."""
    ms, by_plant = decision_cost(row)
    return "-" if ms != ms else f"{ms:.3f}" + (" *(response)*" if by_plant else "")


def per_step(value: float) -> str:
    """Model evaluations a step; '-' where the controller reports none."""
    return "-" if value != value else f"{value:.1f}"


def plural(n: int, word: str) -> str:
    """``1 trial``, ``2 trials``."""
    return f"{n} {word}" + ("" if n == 1 else "s")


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
