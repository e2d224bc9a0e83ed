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
#: Where the beam's maximum is not exact, the searches at these multiples of the period
#: too: a sequence held for k periods is one at the period, and the beam's answers are
#: not ordered by period (pump failure T1: 19.87 at a period of 1 and a beam of 1024,
#: 19.67 at a period of 2 with 256; measured).
HELD_PERIODS = (2, 4, 8, 16)

#: Where a limit is searched: the scenario, the plant's substep and the control period.
Where = tuple[str, float, float]


def floor_limit(where: Where) -> limit.Limit:
    """The limit of one scenario at one time: a beam of ``FLOOR_BEAM``; where that one's
    maximum is not exact, the best of ``WIDE_BEAM`` at the period and at its
    ``HELD_PERIODS`` multiples."""
    scenario, dt, period = where
    found = limit.search(scenario, FLOOR_BEAM, dt, control_period=period)
    if limit.max_lower_bound(scenario, dt=dt, control_period=period) < found.max_imbalance:
        found = min((limit.search(scenario, WIDE_BEAM, dt, control_period=period * k)
                     for k in (1, *HELD_PERIODS)), key=lambda f: f.max_imbalance)
    return found


def where_of(condition: EvaluatedCondition, scenario: str) -> Where:
    return scenario, condition.dt, condition.control_period


class Floor:
    """The limit per condition: the mean over its counted trials (or over ``trials``) of
    the best achievable maximum and total imbalance for each trial's scenario at the
    condition's substep and control period. With a ``pool``, the limits ``wanted`` are
    searched first, side by side in it (each is the same search wherever it runs); any
    other is searched when first asked for."""

    def __init__(self, wanted: Iterable[Where] = (), pool: Executor | None = None):
        self._found: dict[Where, limit.Limit] = {}
        searches = sorted(set(wanted))
        if pool is not None and len(searches) > 1:
            self._found = dict(zip(searches, pool.map(floor_limit, searches)))

    def of(self, scenario: str, dt: float = 1.0, period: float = 1.0) -> limit.Limit:
        where = (scenario, dt, period)
        if where not in self._found:
            self._found[where] = floor_limit(where)
        return self._found[where]

    def exact(self, scenario: str, dt: float = 1.0, period: float = 1.0) -> bool:
        """Whether the limit's maximum is exact (the lower bound meets it) or a beam's."""
        return limit.max_lower_bound(scenario, dt=dt, control_period=period) >= \
            self.of(scenario, dt, period).max_imbalance

    def __call__(self, condition: EvaluatedCondition,
                 trials: Sequence[TrialRecord] | None = None) -> dict[str, float]:
        counted = condition.counted() if trials is None else trials
        if not counted:
            return {metric: float("nan") for metric in METRICS}
        limits = [self.of(*where_of(condition, t.fault)) for t in counted]
        return {metric: float(np.mean([getattr(found, metric) for found in limits]))
                for metric in METRICS}
