"""The limit no controller can beat, per condition: for each trial, the lowest maximum and
total imbalance any valve sequence reaches for its scenario on the noiseless model
(``c130_fuel_sim.limit``), averaged over the trials a table counts.

What the report calls the limit and draws as the dashed line; the sections' numbers
(``paper``, ``beyond``, ``faults``) import it, and ``evaluation`` searches the campaign's
scenarios once, side by side.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from concurrent.futures import Executor

import numpy as np

from c130_bringup.analysis.results import EvaluatedCondition, TrialRecord
from c130_fuel_sim import limit

#: The limit's search beam in reports: for every leak its maximum is exact at any beam
#: (the lower bound meets it), its total within 0.1% of a beam of 4096 here.
FLOOR_BEAM = 256
#: Where the lower bound does not meet it (a pump failure: the worst imbalance comes at
#: the end), the beam's maximum is an upper bound; pump failure T1 at 256 / 1024 / 4096:
#: 22.19 / 19.87 / 19.87, T2 15.37 / 13.60 / 13.44 (measured).
WIDE_BEAM = 1024
#: The metrics the limit bounds, in the order the report's tables give them.
METRICS = ("max_imbalance", "total_imbalance")


def floor_limit(scenario: str) -> limit.Limit:
    """The limit of one scenario: a beam of ``FLOOR_BEAM``, or ``WIDE_BEAM`` where that
    one's maximum is not exact."""
    found = limit.search(scenario, FLOOR_BEAM)
    if limit.max_lower_bound(scenario) < found.max_imbalance:  # not exact: search on
        found = limit.search(scenario, WIDE_BEAM)
    return found


class Floor:
    """The limit per condition: the mean over its counted trials (or over ``trials``) of
    the best achievable maximum and total imbalance for each trial's scenario. With a
    ``pool``, the limits of ``scenarios`` are searched first, side by side in it (each
    is the same search wherever it runs); any other is searched when first asked for."""

    def __init__(self, scenarios: Iterable[str] = (), pool: Executor | None = None):
        self._by_scenario: dict[str, limit.Limit] = {}
        wanted = sorted(set(scenarios))
        if pool is not None and len(wanted) > 1:
            self._by_scenario = dict(zip(wanted, pool.map(floor_limit, wanted)))

    def of(self, scenario: str) -> limit.Limit:
        if scenario not in self._by_scenario:
            self._by_scenario[scenario] = floor_limit(scenario)
        return self._by_scenario[scenario]

    def exact(self, scenario: str) -> bool:
        """Whether the limit's maximum is exact (the lower bound meets it) or a beam's."""
        return limit.max_lower_bound(scenario) >= self.of(scenario).max_imbalance

    def __call__(self, condition: EvaluatedCondition,
                 trials: Sequence[TrialRecord] | None = None) -> dict[str, float]:
        counted = condition.counted() if trials is None else trials
        if not counted:
            return {metric: float("nan") for metric in METRICS}
        return {metric: float(np.mean([getattr(self.of(t.fault), metric) for t in counted]))
                for metric in METRICS}
