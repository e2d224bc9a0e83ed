"""Everything the report of a campaign shows, computed: an ``Evaluation`` holds the
evaluated conditions with their summary rows, what is missing or left out, and the
numbers of each section (``paper``, ``beyond``, ``faults``, ``diagnosis``), so that the
report (``analysis.report``) only renders.

``evaluate`` builds it after the CSVs; the limits and the diagnoser's replays are
searched side by side in ``jobs`` processes, and nothing computed depends on how many.
"""
from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

from c130_bringup.analysis import trade_off
from c130_bringup.analysis.beyond import BeyondNumbers, beyond
from c130_bringup.analysis.diagnosis import DiagnosisNumbers, diagnosed_trials, diagnosis
from c130_bringup.analysis.faults import FaultNumbers, fault_classes
from c130_bringup.analysis.limits import Floor
from c130_bringup.analysis.paper import PaperNumbers, paper
from c130_bringup.analysis.results import Evaluated, EvaluatedCondition, LeftOut, Summary
from c130_fuel_sim import faults

#: The scenarios of the paper's faults 0-6: a campaign that runs only these gets the
#: paper's sections (and the beyond section), one with any other the faults section.
PAPER_SCENARIOS = frozenset(str(faults.paper_scenario(n)) for n in range(7))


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
    paper: PaperNumbers
    beyond: BeyondNumbers | None
    faults: FaultNumbers | None
    diagnosis: DiagnosisNumbers | None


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


def evaluation(directory: Path, conditions: list[EvaluatedCondition],
               summaries: list[Summary], jobs: int = 1) -> Evaluation:
    """The report's numbers for ``conditions`` (with ``summaries``, their rows) of the
    campaign in ``directory``."""
    pairs = list(zip(conditions, summaries))
    papers_faults = all(t.fault in PAPER_SCENARIOS for c, _ in pairs for t in c.trials)
    with ProcessPoolExecutor(jobs) if jobs > 1 else nullcontext() as pool:
        curves = _start_trade_off(directory, pairs, pool)
        floor = Floor([t.fault for c in conditions for t in c.counted()], pool)
        return Evaluation(
            directory, pairs, [(c.name, c.shortfall()) for c in conditions if c.shortfall()],
            sum(row["excluded"] for row in summaries), sum(len(c.trials) for c in conditions),
            {c.name: c.left_out() for c in conditions},
            paper(pairs, pairs if papers_faults else [], floor),
            beyond(pairs, floor) if papers_faults else None,
            None if papers_faults else fault_classes(pairs, floor),
            diagnosis(pairs, curves()) if curves is not None else None)
