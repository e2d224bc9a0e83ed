"""The one tie rule of ``shared/docs/model.md`` ("Ties"): two costs within
``1e-9 * max(1, |cost|)`` of each other are equal, and among equal costs the lowest action
number (the first position) wins.

Exact ties between actions that lead to different states are common (symmetric valve
settings, tanks that are empty or level), and floating point alone breaks them by the last
bits of sums whose order is an accident of the code (a dot product and a fixed-order sum
decide some of them differently). Every decision that picks a best action, state or valve
sequence goes through here, so all are decided one way. Costs are finite float64; a
maximiser passes ``-values``.

Like the model's equations, the rule is a compiled kernel (``state_lowest``, which the
tree backup's compiled episodes call) with a ufunc face for Python (``lowest``): a face
costs about a microsecond from its first call on, where a cached numba function called
from Python takes 10-40 ms to load on its first call, which one-step MPC's first decision
would pay.
"""
from __future__ import annotations

import numpy as np
from numba import guvectorize, njit, vectorize

#: Costs closer than this, relative to the larger of 1 and their size, are equal.
TOLERANCE = 1e-9


@vectorize(["float64(float64)"], cache=True)
def ceiling(cost: float) -> float:
    """The highest cost equal to ``cost`` (a number or an array of them)."""
    return cost + TOLERANCE * max(1.0, abs(cost))


@njit(cache=True)
def state_lowest(costs: np.ndarray) -> int:
    """The position of the best of ``costs`` (1-D): the first of those equal to the lowest."""
    bound = ceiling(costs.min())
    for i in range(costs.shape[0]):
        if costs[i] <= bound:
            return i
    return 0  # not reached: the lowest cost is below its own ceiling


@guvectorize(["void(float64[:], int64[:])"], "(n)->()", cache=True)
def _lowest(costs: np.ndarray, out: np.ndarray) -> None:
    out[0] = state_lowest(costs)


def lowest(costs: np.ndarray) -> int:
    """The position of the best of ``costs`` (1-D): the first of those equal to the lowest."""
    return int(_lowest(costs))


def lowest_each(costs: np.ndarray) -> np.ndarray:
    """``lowest`` of every row of ``costs`` (..., n), at once."""
    return _lowest(np.asarray(costs, dtype=float))


def snapped(costs: np.ndarray) -> np.ndarray:
    """Each cost replaced by the lowest cost it is equal to, so that an exact, stable sort
    of the result (``np.lexsort``) orders costs by the rule and equal ones by position.
    The costs equal to the lowest become the lowest: the ones ``lowest`` chooses among."""
    order = np.argsort(costs)
    ordered = costs[order]
    out = np.empty_like(ordered)
    out[order] = ordered[np.searchsorted(ceiling(ordered), ordered)]
    return out
