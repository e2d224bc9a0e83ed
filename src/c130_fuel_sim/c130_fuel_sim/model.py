"""The C-130 six-tank fuel-transfer model of ``shared/docs/model.md``, with no ROS in it.

Every function takes levels of shape ``(..., 6)`` and valves of shape ``(..., 6)`` and
broadcasts over the leading axes, so a controller can advance the 64 actions from one
state, or a batch of states, in a single call. The plant node and every controller's
look-ahead call this same ``step``: the model the controllers predict with is the plant.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import guvectorize, njit

TANKS = ("T1", "T2", "TLA", "TRA", "T3", "T4")
VALVES = ("V1", "V2", "VLA", "VRA", "V3", "V4")
N_TANKS = len(TANKS)

#: Signed moment arm of each tank about the aircraft's centre line.
MOMENT_ARMS = np.array([3.0, 2.0, 1.0, -1.0, -2.0, -3.0])
FULL_LEVEL = 100.0
#: Engine demand per side and per second of simulated time.
ENGINE_DEMAND_RATE = 10.0
#: Conduit resistance R: an open tank closes 1/R of its gap to the conduit mean per second.
CONDUIT_RESISTANCE = 4.0
#: Leak constant F of the paper's implementation: a leak drains 1/F of the tank per second.
DEFAULT_LEAK_CONSTANT = 8.0
#: The implementation's goal test: a trial ends once the total fuel is at or below this.
EMPTY_TOTAL = 5.0

#: Tanks each side pumps from, in the order the pumps empty them (outer, inner, auxiliary).
LEFT_PUMP_ORDER = (0, 1, 2)
RIGHT_PUMP_ORDER = (5, 4, 3)
_PUMP_ORDER = np.array(LEFT_PUMP_ORDER + RIGHT_PUMP_ORDER)

#: All 64 valve configurations. Action ``a`` opens valve ``i`` when bit ``5 - i`` of ``a``
#: is set, so V1 is the most significant bit: action 0 closes every valve, 63 opens all.
ACTIONS = ((np.arange(64)[:, None] >> np.arange(5, -1, -1)) & 1).astype(float)


def action_index(valves) -> np.ndarray:
    """The action number of each valve configuration (inverse of ``ACTIONS``)."""
    bits = np.asarray(valves).astype(int)
    return bits @ (1 << np.arange(5, -1, -1))


@dataclass(frozen=True)
class Leak:
    """A single-fault scenario: which tank leaks (0 = none, 1-6 = ``TANKS[fault - 1]``),
    from which step of the trial, and how fast (leak constant F)."""

    fault: int = 0
    leak_constant: float = DEFAULT_LEAK_CONSTANT
    onset_step: int = 0

    def __post_init__(self):
        if not 0 <= self.fault <= N_TANKS:
            raise ValueError(f"fault must be 0 (none) or 1-6, not {self.fault}")
        if not self.leak_constant > 0:
            raise ValueError(f"leak_constant must be positive, not {self.leak_constant}")
        if self.onset_step < 0:
            raise ValueError(f"onset_step must be >= 0, not {self.onset_step}")

    @property
    def tank(self) -> str:
        return TANKS[self.fault - 1] if self.fault else "none"

    def drain(self, step_index: int = 0) -> np.ndarray:
        """Per-tank drain rate (1/F on the leaking tank, 0 elsewhere) at a trial step."""
        rates = np.zeros(N_TANKS)
        if self.fault and step_index >= self.onset_step:
            rates[self.fault - 1] = 1.0 / self.leak_constant
        return rates


NO_LEAK = Leak()


# The per-state equations are compiled (numba), one state per call, and the functions
# below are their broadcasting faces (gufuncs). The plant, the MPC's batched search and the
# tree backup's compiled episodes all run these same kernels. Every sum runs tank by tank
# in a fixed order, so a state's numbers do not depend on the batch it came in nor on the
# BLAS kernel a CPU picks (numpy's ``levels @ MOMENT_ARMS`` did: a state's imbalance
# differed in the last bit between a single state and a batch, and between machines).

@njit(cache=True)
def state_total(levels) -> float:
    total = 0.0
    for i in range(N_TANKS):
        total += levels[i]
    return total


@njit(cache=True)
def state_imbalance(levels) -> float:
    moment = 0.0
    for i in range(N_TANKS):
        moment += levels[i] * MOMENT_ARMS[i]
    return abs(moment)


@njit(cache=True)
def state_is_terminal(levels) -> bool:
    return state_total(levels) <= EMPTY_TOTAL


@njit(cache=True)
def state_reward(next_levels) -> float:
    return (state_total(next_levels) / (N_TANKS * FULL_LEVEL)
            + 1.0 / (1.0 + state_imbalance(next_levels)))


@njit(cache=True)
def state_hierarchy(levels) -> int:
    return 1 + int(math.floor(math.log10(1.0 + state_imbalance(levels))))


@njit(cache=True)
def state_step(levels, valves, drain, dt, out) -> None:
    """One state's next levels into ``out`` (model.md's steps 1-4, in their order)."""
    demand = ENGINE_DEMAND_RATE * dt
    totals = np.empty(2)
    for side in range(2):
        order = _PUMP_ORDER[3 * side:3 * side + 3]
        totals[side] = (levels[order[0]] + levels[order[1]]) + levels[order[2]]
    n_open, weighted = 0.0, 0.0
    for side in range(2):
        # Each side supplies its demand, or all it has; a side that has its demand also
        # covers the other's deficit as far as it can (the four cases of model.md).
        supply = min(totals[side], max(demand, 2 * demand - totals[1 - side]))
        # In pump order each tank gives what is still owed after the tanks before it.
        held = 0.0  # the side's running total, this tank included
        for k in range(3):
            tank = _PUMP_ORDER[3 * side + k]
            held += levels[tank]
            owed = supply - (held - levels[tank])
            out[tank] = levels[tank] - min(max(owed, 0.0), levels[tank])
    for i in range(N_TANKS):
        n_open += valves[i]
        weighted += valves[i] * out[i]
    # With no valve open the numerator is 0, and so is the conduit mean (model.md: p = 0).
    conduit = weighted / max(n_open, 1.0)
    for i in range(N_TANKS):
        pumped = out[i]
        nxt = pumped + valves[i] * (conduit - pumped) * (dt / CONDUIT_RESISTANCE)
        out[i] = max(nxt - drain[i] * pumped * dt, 0.0)


@guvectorize(["void(float64[:], float64[:])"], "(n)->()", cache=True)
def _imbalance(levels, out):
    out[0] = state_imbalance(levels)


@guvectorize(["void(float64[:], float64[:])"], "(n)->()", cache=True)
def _total_fuel(levels, out):
    out[0] = state_total(levels)


@guvectorize(["void(float64[:], boolean[:])"], "(n)->()", cache=True)
def _is_terminal(levels, out):
    out[0] = state_is_terminal(levels)


@guvectorize(["void(float64[:], float64[:])"], "(n)->()", cache=True)
def _reward(next_levels, out):
    out[0] = state_reward(next_levels)


@guvectorize(["void(float64[:], int64[:])"], "(n)->()", cache=True)
def _hierarchy(levels, out):
    out[0] = state_hierarchy(levels)


@guvectorize(["void(float64[:], float64[:], float64[:], float64, float64[:])"],
             "(n),(n),(n),()->(n)", cache=True)
def _step(levels, valves, drain, dt, out):
    state_step(levels, valves, drain, dt, out)


def imbalance(levels) -> np.ndarray:
    """The paper's distance map D: the magnitude of the moment about the centre line."""
    return _imbalance(np.asarray(levels, dtype=float))


def total_fuel(levels) -> np.ndarray:
    return _total_fuel(np.asarray(levels, dtype=float))


def is_terminal(levels) -> np.ndarray:
    """The trial-end (goal) test of the authors' implementation."""
    return _is_terminal(np.asarray(levels, dtype=float))


def reward(next_levels) -> np.ndarray:
    """R(s, s'): more fuel left and a smaller imbalance are both rewarded."""
    return _reward(np.asarray(next_levels, dtype=float))


def hierarchy(levels) -> np.ndarray:
    """H(s), the number of model steps an RL look-ahead action lasts at state s.

    The paper writes ``1 + log10(1 + D)``; the authors' implementation rounded the log
    term down, which makes H a whole number of steps of the discrete model. We do the same.
    """
    return _hierarchy(np.asarray(levels, dtype=float))


_NO_DRAIN = np.zeros(N_TANKS)


def step(levels, valves, drain=None, dt: float = 1.0) -> np.ndarray:
    """Levels after one step of duration ``dt`` with the valve configuration ``valves``.

    ``drain`` is the per-tank leak rate (``Leak.drain``); ``None`` means no leak. Conduit
    transfer and leak both act on the post-pump levels, applied together (model.md 3-4).
    """
    return _step(np.asarray(levels, dtype=float), np.asarray(valves, dtype=float),
                 _NO_DRAIN if drain is None else np.asarray(drain, dtype=float), float(dt))


def initial_levels() -> np.ndarray:
    return np.full(N_TANKS, FULL_LEVEL)
