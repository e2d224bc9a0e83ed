"""Everything the report of a campaign shows, computed: an ``Evaluation`` holds the
evaluated conditions with their summary rows, what is missing or left out, and the
numbers of each section (``paper``, ``beyond``, ``faults``, ``diagnosis``, ``wear``,
and the ``scoreboard`` every campaign has), so that the report (``analysis.report``) only
renders.

``evaluate`` builds it after the CSVs; the limits and the diagnoser's replays are
searched side by side in ``jobs`` processes, and nothing computed depends on how many.
"""
from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

from c130_bringup.analysis import trade_off
from c130_bringup.analysis.beyond import BeyondNumbers, beyond
from c130_bringup.analysis.diagnosis import DiagnosisNumbers, diagnosed_trials, diagnosis
from c130_bringup.analysis.faults import FaultNumbers, fault_classes
from c130_bringup.analysis.in_time import TimeNumbers, in_time, timed
from c130_bringup.analysis.limits import METRICS, Floor, where_of
from c130_bringup.analysis.paper import PaperNumbers, paper
from c130_bringup.analysis.results import Evaluated, EvaluatedCondition, LeftOut, Summary
from c130_bringup.analysis.scoreboard import Scoreboard, scoreboard
from c130_bringup.analysis.wear import WearNumbers, wear
from c130_fuel_sim import faults, metrics

#: The scenarios of the paper's faults 0-6: a campaign that runs only these gets the
#: paper's sections (and the beyond section), one with any other the faults section.
PAPER_SCENARIOS = frozenset(str(faults.paper_scenario(n)) for n in range(7))
#: A condition counting this many trials or fewer gets a word of caution: Student's t
#: stretches its standard error 12.7 times at n = 2, 4.3 at n = 3 (2.8 at n = 5).
SMALL = 3


@dataclass(frozen=True)
class SmallSample:
    """The conditions that count one small number of trials."""

    trials: int
    conditions: int
    t: float | None
    """Student's t that stretches their standard error into the 95% interval (None for
    one trial: no interval)."""


@dataclass
class Evaluation:
    directory: Path
    pairs: list[Evaluated]
    """Every condition with its summary row, in the campaign's order."""
    shortfalls: list[tuple[str, str]]
    """(condition, what is missing) of the conditions missing or incomplete."""
    excluded: int
    """Trials left out of the means, over every condition."""
    trials: int
    """Trials recorded, over every condition."""
    left_out: dict[str, list[LeftOut]]
    """By condition, why its trials were left out, each reason once."""
    planned: bool
    """``campaign.json`` says what the campaign plans (``pairs`` is that)."""
    leftovers: list[str]
    """Condition directories the campaign does not plan (an earlier config's), left out."""
    small: list[SmallSample]
    """The conditions counting ``SMALL`` trials or fewer (but none), by their count."""
    cut_at_zero: bool
    """Some interval of an imbalance the report gives reaches below 0 by Student's t,
    which an imbalance cannot (the report cuts it at 0)."""
    limits: dict[str, dict[str, float]]
    """By condition, the limit for its counted trials (``limits.Floor``)."""
    paper: PaperNumbers | None
    """None when every condition's time is another than the paper's."""
    beyond: BeyondNumbers | None
    faults: FaultNumbers | None
    diagnosis: DiagnosisNumbers | None
    time: TimeNumbers | None
    scoreboard: Scoreboard
    wear: WearNumbers | None
    """None when no trial's fault grows."""
    limits_searched: int
    """The limits this evaluation searched, not finding them in the packaged table
    (``limits.Floor``): 0 for the packaged campaigns while the table is of this code."""


def _start_trade_off(directory: Path, pairs: list[Evaluated], pool: Executor | None,
                     ) -> Callable[[], dict[float, trade_off.Curve]] | None:
    """The diagnoser's replays, started in ``pool`` (or, with none, to be computed when
    asked): call the answer for their curves. None when no trial was diagnosed by a
    diagnoser."""
    if not diagnosed_trials(pairs):
        return None
    replays = trade_off.tasks(directory, pairs)
    if pool is None:
        return lambda: {sigma: trade_off.curve(*task) for sigma, task in replays.items()}
    pending = {sigma: pool.submit(trade_off.curve, *task) for sigma, task in replays.items()}
    return lambda: {sigma: future.result() for sigma, future in pending.items()}


def _small(summaries: list[Summary]) -> list[SmallSample]:
    counts = Counter(row["trials"] for row in summaries if 0 < row["trials"] <= SMALL)
    return [SmallSample(n, k, metrics.t_975(n - 1) if n > 1 else None)
            for n, k in sorted(counts.items())]


def _cut_at_zero(summaries: list[Summary], found: DiagnosisNumbers | None) -> bool:
    lows = [row[f"{metric}_ci_low"] for row in summaries for metric in METRICS]
    lows += [low for row in (found.outcomes if found else []) for _, low, _ in row.means.values()]
    return any(low < 0 for low in lows)


def evaluation(directory: Path, conditions: list[EvaluatedCondition],
               summaries: list[Summary], jobs: int = 1, leftovers: Sequence[str] = (),
               ) -> Evaluation:
    """The report's numbers for ``conditions`` (with ``summaries``, their rows) of the
    campaign in ``directory``; ``leftovers``: its condition directories it does not
    plan. The conditions whose time is not the paper's make the time section alone."""
    every = list(zip(conditions, summaries))
    pairs = [p for p in every if not timed(p[0])]
    papers_faults = all(t.fault in PAPER_SCENARIOS for c, _ in pairs for t in c.trials)
    with ProcessPoolExecutor(jobs) if jobs > 1 else nullcontext() as pool:
        curves = _start_trade_off(directory, pairs, pool)
        floor = Floor([where_of(c, t.fault) for c in conditions for t in c.counted()], pool)
        found = diagnosis(pairs, curves()) if curves is not None else None
        limits = {c.name: floor(c) for c in conditions}
        sections = (paper(pairs, pairs if papers_faults else [], floor) if pairs else None,
                    beyond(pairs, floor) if papers_faults else None,
                    None if papers_faults else fault_classes(pairs, floor), found,
                    in_time(every, floor), scoreboard(every, floor), wear(pairs, floor))
        return Evaluation(
            directory, every, [(c.name, c.shortfall()) for c in conditions if c.shortfall()],
            sum(row["excluded"] for row in summaries), sum(len(c.trials) for c in conditions),
            {c.name: c.left_out() for c in conditions},
            any(c.planned is not None for c in conditions), list(leftovers), _small(summaries),
            _cut_at_zero(summaries, found), limits, *sections, floor.searches)
