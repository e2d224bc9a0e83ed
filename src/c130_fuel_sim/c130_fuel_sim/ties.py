"""The one tie rule of ``shared/docs/model.md`` ("Ties"): two costs within
``1e-9 * max(1, |cost|)`` of each other are equal, and among equal costs the lowest action
number (the first position) wins.

Exact ties between actions that lead to different states are common (symmetric valve
settings, tanks that are empty or level), and floating point alone breaks them by the last
bits of sums whose order is an accident of the code (a dot product and a fixed-order sum
decide some of them differently). Every decision that picks a best action, state or valve
sequence goes through here, so all are decided one way. The functions take 1-D float64
arrays of finite costs (a maximiser passes ``-values``). ``ceiling`` and ``lowest`` are
compiled (numba): a kernel calls them as they are, and a decision made in Python pays half
a microsecond, less than ``np.argmin``'s call.
"""
from __future__ import annotations

import numpy as np
from numba import njit

#: Costs closer than this, relative to the larger of 1 and their size, are equal.
TOLERANCE = 1e-9


@njit(cache=True)
def ceiling(cost):
    """The highest cost equal to ``cost`` (a number or an array of them)."""
    return cost + TOLERANCE * np.maximum(1.0, np.abs(cost))


@njit(cache=True)
def lowest(costs) -> int:
    """The position of the best cost: the first of those equal to the lowest."""
    return int(np.argmax(costs <= ceiling(costs.min())))


def snapped(costs: np.ndarray) -> np.ndarray:
    """Each cost replaced by the lowest cost it is equal to, so that an exact, stable sort
    of the result (``np.lexsort``) orders costs by the rule and equal ones by position.
    The costs equal to the lowest become the lowest: the ones ``lowest`` chooses among."""
    order = np.argsort(costs)
    ordered = costs[order]
    out = np.empty_like(ordered)
    out[order] = ordered[np.searchsorted(ceiling(ordered), ordered)]
    return out
