"""The limit no controller can beat: the lowest maximum imbalance any valve sequence
reaches on the noiseless model of a scenario, with the lowest total imbalance as the
second criterion. Sensor faults change what is measured, never what valves can do, so a
scenario's limit is that of its tank and valve faults.

In time (model.md, "Time"): a sequence holds one action a control period, the plant
takes the period's substeps of ``plant_dt`` with it, and the metrics are those of every
substep (the maximum over them, the total their trapezoids with spacing ``plant_dt``),
the end test after each, so a trial's last period may be short. At the paper's period
(``plant_dt`` = period = 1) it is one step of the model an action, bit for bit the
search that knew no time.

A trial is 25-31 periods of 64 actions, far too many sequences to enumerate, so the search
is a beam search over whole trials: at every period each kept state is advanced by all 64
actions (a compiled loop over the children that runs the plant's own substeps,
``model.segment``), children that reach the same levels are merged (the dynamics depend
on the levels and the time alone, and every child of a period ends at the same time, so
only the best history of a state matters), and the ``beam`` children best by (running
maximum, running total) are kept. Every answer is a real valve sequence, replayed through
the plant itself (``FuelPlant``) to check it, so it is achievable: an upper bound on the
limit. The exact limit at a period is no better than at a divisor of it (each action held
twice is a sequence of the shorter period); the beam's answers need not be so ordered,
and where the worst imbalance comes late they are far from it at short periods: pump
failure T1 reaches 19.67 at a period of 2 with a beam of 256, 19.87 at 1 with 1024; at
``plant_dt`` 0.25 with a beam of 256, 39.03 at a period of 0.25 and 10.27 at 4, an answer
the search at 0.25 missed (measured). A leak's are ordered (leak T2 there: 26.69 at
0.25, 26.72 at 0.5 to 4).

``max_lower_bound`` enumerates every sequence of the first periods, which no trial can do
better than; at the paper's period it meets the beam's maximum for every leak (the worst
imbalance comes in the first two steps, before any valve setting can have moved fuel
across), so the maximum is exact and only the total, the second criterion, is a beam
result. Where it does not meet it (a pump failure's worst imbalance comes late, and at
finer substeps a leak's may come after two periods: leak T2 at ``plant_dt`` 0.5, 25.63
against 25.90), ``best_achievable`` says so. On a horizon short enough to enumerate
(``horizon``), ``exhaustive`` is the exact answer to hold the beam against.

Every comparison of those floats follows model.md's tie rule (``ties``): values within
1e-9 are equal. Of equal children the beam keeps the first in its own order (that of
their parents, which the rule ranked a step before, then the action number), so the
history a merged state keeps and the states that fill the beam do not depend on the last
bits of the running sums; of equal finished trials it reports the lowest valve sequence
(compared action number by action number, first step first).
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import model, ties
from .plant import FuelPlant, substeps_per_period

#: Levels equal to this many decimals are one state when the beam merges children.
MERGE_DECIMALS = 9
DEFAULT_BEAM = 1024
#: A finished trial: its maximum and total imbalance and its valve sequence.
Found = tuple[float, float, tuple[int, ...]]


@dataclass(frozen=True)
class Limit:
    scenario: str
    """The scenario, canonical."""
    max_imbalance: float
    total_imbalance: float
    actions: tuple[int, ...]
    """The valve sequence (action numbers) that reaches it."""


def _rank(running_max: np.ndarray, running_total: np.ndarray) -> np.ndarray:
    """Indices from best to worst: max first, total second, by the tie rule; equal ones
    in the order they are given."""
    return np.lexsort((ties.snapped(running_total), ties.snapped(running_max)))


def _best(found: list[Found]) -> Found:
    """The best of trials found, (max, total, actions), by the tie rule: of equal ones,
    the lowest valve sequence."""
    worst = ties.snapped(np.array([f[0] for f in found]))
    total = ties.snapped(np.array([f[1] for f in found]))
    return found[min(range(len(found)), key=lambda k: (worst[k], total[k], found[k][2]))]


def _best_of_step(worst: np.ndarray, total: np.ndarray, paths: np.ndarray) -> Found:
    """``_best`` of one step's finished trials, given as arrays (only those equal to the
    step's best become tuples)."""
    worst_key, total_key = ties.snapped(worst), ties.snapped(total)
    first = np.lexsort((total_key, worst_key))[0]
    equal = np.flatnonzero((worst_key == worst_key[first]) & (total_key == total_key[first]))
    return _best([(float(worst[i]), float(total[i]), tuple(int(a) for a in paths[i]))
                  for i in equal])


def _first_of_each(rows: np.ndarray) -> np.ndarray:
    """The position of the first of each set of equal rows, ascending: what
    ``np.unique(rows, axis=0, return_index=True)`` finds (numpy's sort of whole rows was
    most of a search's time). The rows are sorted, stably, by a hash of their bits; equal
    rows hash alike, and if two different rows meet in a run of one hash the columns are
    sorted instead, so the answer is exact."""
    bits = (rows + 0.0).view(np.uint64)  # + 0.0: -0.0 is 0.0, as comparisons take it
    key = bits[:, 0].copy()
    for column in range(1, bits.shape[1]):
        key = key * np.uint64(0x9E3779B97F4A7C15) ^ bits[:, column]
    order = np.argsort(key, kind="stable")
    ranked = rows[order]
    differ = (ranked[1:] != ranked[:-1]).any(axis=1)
    if (differ & (key[order][1:] == key[order][:-1])).any():
        order = np.lexsort(rows.T[::-1])
        ranked = rows[order]
        differ = (ranked[1:] != ranked[:-1]).any(axis=1)
    return np.sort(order[np.concatenate(([True], differ))[:len(rows)]])


@njit(cache=True)
def _expand(levels: np.ndarray, running_max: np.ndarray, running_sum: np.ndarray, ended: np.ndarray,
            actions: np.ndarray, effects: np.ndarray, counts: np.ndarray, after: np.ndarray,
            dt: float, children: np.ndarray, worst: np.ndarray, total: np.ndarray,
            stopped: np.ndarray) -> None:
    """Every state of ``levels`` under each of ``actions`` for one control period, child
    ``i * len(actions) + a``: the plant's substeps with the action held (``model.segment``,
    one piece of ``counts[k]`` substeps under ``effects[k]`` between two onsets, the end
    test after each piece with the pumps ``after[k]`` of the time it ends), into
    ``children``; the running maximum and trapezoid sum (unit spacing) of the imbalance at
    every substep into ``worst`` and ``total``, and whether the trial ended into
    ``stopped``. A parent that had ``ended`` is carried over as it is."""
    series = np.empty((counts.max(), model.N_TANKS))
    for i in range(levels.shape[0]):
        start = model.state_imbalance(levels[i])
        for a in range(actions.shape[0]):
            c = i * actions.shape[0] + a
            children[c] = levels[i]
            worst[c], total[c], stopped[c] = running_max[i], running_sum[i], ended[i]
            before = start
            for k in range(0 if ended[i] else counts.shape[0]):
                taken = model.segment(children[c], actions[a], effects[k], dt,
                                      series[:counts[k]])
                for r in range(taken):
                    imbalance = model.state_imbalance(series[r])
                    worst[c] = max(worst[c], imbalance)
                    total[c] += (before + imbalance) / 2.0
                    before = imbalance
                children[c] = series[taken - 1]
                if taken < counts[k] or model.state_is_terminal(children[c], after[k]):
                    stopped[c] = True
                    break


def _children(levels: np.ndarray, running_max: np.ndarray, running_sum: np.ndarray,
              ended: np.ndarray, scenario: model.Scenario, period: int, dt: float,
              substeps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``_expand`` of control period ``period`` (of ``substeps`` substeps of ``dt``), every
    action: (the children, their running maxima and sums, whether they ended). The period
    is cut where a substep's effects change (an onset), as the plant cuts its segments."""
    first = period * substeps
    pieces: list[list] = []
    for j in range(first, first + substeps):
        effects = scenario.effects(j * dt)
        if not pieces or effects is not pieces[-1][0]:  # one array per span between onsets
            pieces.append([effects, 0, j])
        pieces[-1][1] += 1
    ends = [start + count for _, count, start in pieces]
    n = len(levels) * len(model.ACTIONS)
    children, worst, total = np.empty((n, model.N_TANKS)), np.empty(n), np.empty(n)
    stopped = np.empty(n, dtype=bool)
    _expand(levels, running_max, running_sum, ended, model.ACTIONS,
            np.array([effects for effects, _, _ in pieces]),
            np.array([count for _, count, _ in pieces]),
            np.array([scenario.effects(end * dt)[model.PUMP] for end in ends]), float(dt),
            children, worst, total, stopped)
    return children, worst, total, stopped


def search(scenario: model.Scenario | str | int, beam: int = DEFAULT_BEAM, dt: float = 1.0,
           horizon: int | None = None, control_period: float | None = None) -> Limit:
    """The best valve sequence the beam finds for a trial of ``scenario`` (a Scenario, a
    scenario string or a paper fault number) on the plant in substeps of ``dt`` (its
    ``plant_dt``), one action a ``control_period`` (a whole multiple of ``dt``; None:
    ``dt``): until the trial's end test, or over the first ``horizon`` periods when given
    (a shorter problem)."""
    scenario = model.parse(scenario)
    if beam < 1:
        raise ValueError(f"beam must be >= 1, not {beam}")
    substeps = substeps_per_period(dt, control_period or dt)
    levels = model.initial_levels()[None, :]
    running_max = model.imbalance(levels)
    running_sum = np.zeros(1)  # the trapezoids at unit spacing: the total is it times dt
    paths = np.zeros((1, 0), dtype=int)
    finished: list[Found] = []
    best: Found | None = None
    n_actions = len(model.ACTIONS)
    period = 0
    while len(levels) and (horizon is None or period < horizon):
        children, child_max, child_sum, ended = _children(
            levels, running_max, running_sum, np.zeros(len(levels), dtype=bool), scenario,
            period, dt, substeps)
        child_paths = np.hstack([np.repeat(paths, n_actions, axis=0),
                                 np.tile(np.arange(n_actions), len(levels))[:, None]])
        period += 1
        if horizon is not None and period == horizon:
            ended = np.ones_like(ended)
        if ended.any():
            finished.append(_best_of_step(child_max[ended], child_sum[ended],
                                          child_paths[ended]))
            best = _best(finished)
        going = ~ended
        if best is not None:  # a state already worse than a finished trial cannot win or tie
            going &= ((child_max <= ties.ceiling(best[0]))
                      & ((child_max < best[0]) | (child_sum <= ties.ceiling(best[1]))))
        children, child_max = children[going], child_max[going]
        child_sum, child_paths = child_sum[going], child_paths[going]
        order = _rank(child_max, child_sum)  # best first, so the first is kept
        keep = order[_first_of_each(np.round(children[order], MERGE_DECIMALS))][:beam]
        levels, running_max = children[keep], child_max[keep]
        running_sum, paths = child_sum[keep], child_paths[keep]
    if best is None:
        raise RuntimeError("the search ended no trial")
    return Limit(str(scenario), best[0], best[1] * dt, best[2])


def replay(scenario: model.Scenario | str | int, actions: Iterable[int], dt: float = 1.0,
           control_period: float | None = None) -> np.ndarray:
    """The true levels at every substep of the noiseless trial that applies ``actions`` in
    turn, one a control period: the plant's own (``FuelPlant``)."""
    plant = FuelPlant(plant_dt=dt, scenario=model.parse(scenario),
                      control_period=control_period)
    for action in actions:
        plant.step(model.ACTIONS[action])
    return np.array(plant.series)


def exhaustive(scenario: model.Scenario | str | int, horizon: int, dt: float = 1.0,
               control_period: float | None = None) -> tuple[float, float]:
    """(max, total) imbalance of the best of all 64**horizon sequences over the first
    ``horizon`` control periods (each state stopping at the trial's end): the exact
    answer, for horizons short enough to enumerate."""
    scenario = model.parse(scenario)
    substeps = substeps_per_period(dt, control_period or dt)
    levels = model.initial_levels()[None, :]
    worst, total = model.imbalance(levels), np.zeros(1)
    ended = np.zeros(1, dtype=bool)
    for period in range(horizon):
        levels, worst, total, ended = _children(levels, worst, total, ended, scenario,
                                                period, dt, substeps)
    i = _rank(worst, total)[0]
    return float(worst[i]), float(total[i] * dt)


def max_lower_bound(scenario: model.Scenario | str | int, horizon: int = 2, dt: float = 1.0,
                    control_period: float | None = None) -> float:
    """No valve sequence keeps the maximum imbalance of a whole trial below this: its first
    ``horizon`` periods are one of the sequences ``exhaustive`` enumerates. Where it equals
    the search's maximum, that maximum is exact, not just achievable."""
    return exhaustive(scenario, horizon, dt, control_period)[0]
