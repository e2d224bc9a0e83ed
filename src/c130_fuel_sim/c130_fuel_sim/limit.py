"""The limit no controller can beat: the lowest maximum imbalance any valve sequence
reaches on the noiseless model of a scenario, with the lowest total imbalance as the
second criterion. Sensor faults change what is measured, never what valves can do, so a
scenario's limit is that of its tank and valve faults.

A trial is 25-31 steps of 64 actions, far too many sequences to enumerate, so the search
is a beam search over whole trials: at every step each kept state is advanced by all 64
actions at once (``model.step`` broadcasts), children that reach the same levels are
merged (the dynamics depend on the levels alone, so only the best history of a state
matters), and the ``beam`` children best by (running maximum, running total) are kept.
Every answer is a real valve sequence, replayed through ``model.step`` to check it, so it
is achievable: an upper bound on the limit. ``max_lower_bound`` enumerates every sequence
of the first steps, which no trial can do better than; on this plant it meets the beam's
maximum for every leak (the worst imbalance comes in the first two steps, before any
valve setting can have moved fuel across), so the maximum is exact and only the total,
the second criterion, is a beam result. Where it does not meet it (a pump failure's worst
imbalance comes late), ``best_achievable`` says so. On a horizon short enough to enumerate
(``horizon``), ``exhaustive`` is the exact answer to hold the beam against.

Every comparison of those floats follows model.md's tie rule (``ties``): values within
1e-9 are equal. Of equal children the beam keeps the first in its own order (that of
their parents, which the rule ranked a step before, then the action number), so the
history a merged state keeps and the states that fill the beam do not depend on the last
bits of the running sums; of equal finished trials it reports the lowest valve sequence
(compared action number by action number, first step first).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import model, ties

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


def _rank(running_max, running_total) -> np.ndarray:
    """Indices from best to worst: max first, total second, by the tie rule; equal ones
    in the order they are given."""
    return np.lexsort((ties.snapped(running_total), ties.snapped(running_max)))


def _best(found: list[Found]) -> Found:
    """The best of trials found, (max, total, actions), by the tie rule: of equal ones,
    the lowest valve sequence."""
    worst = ties.snapped(np.array([f[0] for f in found]))
    total = ties.snapped(np.array([f[1] for f in found]))
    return found[min(range(len(found)), key=lambda k: (worst[k], total[k], found[k][2]))]


def _best_of_step(worst, total, paths) -> Found:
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


def search(scenario, beam: int = DEFAULT_BEAM, dt: float = 1.0,
           horizon: int | None = None) -> Limit:
    """The best valve sequence the beam finds for a trial of ``scenario`` (a Scenario, a
    scenario string or a paper fault number): until the trial's end test, or over the
    first ``horizon`` steps when given (a shorter problem). Step k starts at time
    ``k * dt``, where the scenario's onsets and ramps are times."""
    scenario = model.parse(scenario)
    if beam < 1:
        raise ValueError(f"beam must be >= 1, not {beam}")
    levels = model.initial_levels()[None, :]
    running_max = model.imbalance(levels)
    running_total = np.zeros(1)
    paths = np.zeros((1, 0), dtype=int)
    finished: list[Found] = []
    best: Found | None = None
    n_actions = len(model.ACTIONS)
    step = 0
    while len(levels) and (horizon is None or step < horizon):
        children = model.step(levels[:, None, :], model.ACTIONS[None, :, :],
                              scenario.effects(step * dt), dt).reshape(-1, model.N_TANKS)
        parent = np.repeat(np.arange(len(levels)), n_actions)
        d_before = model.imbalance(levels)[parent]
        d_after = model.imbalance(children)
        child_max = np.maximum(running_max[parent], d_after)
        child_total = running_total[parent] + (d_before + d_after) / 2.0
        child_paths = np.hstack([paths[parent], np.tile(np.arange(n_actions),
                                                        len(levels))[:, None]])
        step += 1
        ended = model.is_terminal(children, scenario.effects(step * dt))
        if horizon is not None and step == horizon:
            ended = np.ones_like(ended)
        if ended.any():
            finished.append(_best_of_step(child_max[ended], child_total[ended],
                                          child_paths[ended]))
            best = _best(finished)
        going = ~ended
        if best is not None:  # a state already worse than a finished trial cannot win or tie
            going &= ((child_max <= ties.ceiling(best[0]))
                      & ((child_max < best[0]) | (child_total <= ties.ceiling(best[1]))))
        children, child_max = children[going], child_max[going]
        child_total, child_paths = child_total[going], child_paths[going]
        order = _rank(child_max, child_total)  # best first, so the first is kept
        keep = order[_first_of_each(np.round(children[order], MERGE_DECIMALS))][:beam]
        levels, running_max = children[keep], child_max[keep]
        running_total, paths = child_total[keep], child_paths[keep]
    if best is None:
        raise RuntimeError("the search ended no trial")
    return Limit(str(scenario), *best)


def replay(scenario, actions, dt: float = 1.0) -> np.ndarray:
    """The true levels of the noiseless trial that applies ``actions`` in turn."""
    scenario = model.parse(scenario)
    levels = [model.initial_levels()]
    for step, action in enumerate(actions):
        levels.append(model.step(levels[-1], model.ACTIONS[action],
                                 scenario.effects(step * dt), dt))
    return np.array(levels)


def exhaustive(scenario, horizon: int, dt: float = 1.0) -> tuple[float, float]:
    """(max, total) imbalance of the best of all 64**horizon sequences over the first
    ``horizon`` steps: the exact answer, for horizons short enough to enumerate."""
    scenario = model.parse(scenario)
    levels = model.initial_levels()[None, :]
    series = [model.imbalance(levels)]
    for step in range(horizon):
        levels = model.step(levels[:, None, :], model.ACTIONS[None, :, :],
                            scenario.effects(step * dt), dt).reshape(-1, model.N_TANKS)
        series = [np.repeat(s, len(model.ACTIONS)) for s in series]
        series.append(model.imbalance(levels))
    rows = np.array(series)
    worst = rows.max(axis=0)
    total = ((rows[1:] + rows[:-1]) / 2.0).sum(axis=0)
    i = _rank(worst, total)[0]
    return float(worst[i]), float(total[i])


def max_lower_bound(scenario, horizon: int = 2, dt: float = 1.0) -> float:
    """No valve sequence keeps the maximum imbalance of a whole trial below this: its first
    ``horizon`` steps are one of the sequences ``exhaustive`` enumerates. Where it equals
    the search's maximum, that maximum is exact, not just achievable."""
    return exhaustive(scenario, horizon, dt)[0]
