"""The C-130 six-tank fuel-transfer model of ``shared/docs/model.md``, with no ROS in it.

Every function takes levels of shape ``(..., 6)`` and valves of shape ``(..., 6)`` and
broadcasts over the leading axes, so a controller can advance the 64 actions from one
state, or a batch of states, in a single call. The plant node and every controller's
look-ahead call this same ``step``: the model the controllers predict with is the plant.
"""
from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import guvectorize, njit

from .faults import (  # noqa: F401  (re-exported: the scenarios' names live here too)
    DRAIN,
    FLOW,
    FORCE,
    GATE,
    NO_FAULT,
    NOMINAL_EFFECTS,
    PUMP,
    FaultError,
    Scenario,
    canonical,
    paper_scenario,
    parse,
)
from .fuel_system import (  # noqa: F401  (re-exported: the model's names live here)
    ACTIONS,
    CONDUIT_RESISTANCE,
    DEFAULT_LEAK_CONSTANT,
    EMPTY_TOTAL,
    ENGINE_DEMAND_RATE,
    FULL_LEVEL,
    LEFT_PUMP_ORDER,
    MOMENT_ARMS,
    N_TANKS,
    RIGHT_PUMP_ORDER,
    TANKS,
    VALVES,
    action_index,
)

_PUMP_ORDER = np.array(LEFT_PUMP_ORDER + RIGHT_PUMP_ORDER)


# The per-state equations are compiled (numba), one state per call, and the functions
# below are their broadcasting faces (gufuncs). The plant, the MPC's batched search and the
# tree backup's compiled episodes all run these same kernels. Every sum runs tank by tank
# in a fixed order, so a state's numbers do not depend on the batch it came in nor on the
# BLAS kernel a CPU picks (numpy's ``levels @ MOMENT_ARMS`` did: a state's imbalance
# differed in the last bit between a single state and a batch, and between machines).

@njit(cache=True)
def state_total(levels: np.ndarray) -> float:
    total = 0.0
    for i in range(N_TANKS):
        total += levels[i]
    return total


@njit(cache=True)
def state_imbalance(levels: np.ndarray) -> float:
    moment = 0.0
    for i in range(N_TANKS):
        moment += levels[i] * MOMENT_ARMS[i]
    return abs(moment)


@njit(cache=True)
def state_is_terminal(levels: np.ndarray, pumps: np.ndarray) -> bool:
    """The trial-end test: the fuel in tanks with a working pump (``pumps``, the effects'
    pump row: a capacity above 0, a degraded pump included) is at or below
    ``EMPTY_TOTAL``. With every pump working that is the total fuel, the implementation's
    goal test."""
    pumpable = 0.0
    for i in range(N_TANKS):
        if pumps[i] > 0.0:
            pumpable += levels[i]
    return pumpable <= EMPTY_TOTAL


@njit(cache=True)
def state_reward(next_levels: np.ndarray) -> float:
    return (state_total(next_levels) / (N_TANKS * FULL_LEVEL)
            + 1.0 / (1.0 + state_imbalance(next_levels)))


@njit(cache=True)
def state_hierarchy(levels: np.ndarray) -> int:
    return 1 + int(math.floor(math.log10(1.0 + state_imbalance(levels))))


@njit(cache=True, inline="always")
def _deliverable(level: float, capacity: float, most: float) -> float:
    """What a tank's pump can deliver in a substep: its level, at most ``capacity`` times
    ``most`` (2E, both engines' demand: model.md's degraded pumps). A healthy pump's
    tank gives its level as it is (a tank above 2E never limits a side's supply, so the
    doubles are the paper's); a failed one's (capacity 0) nothing."""
    return level if capacity >= 1.0 else min(level, capacity * most)


@njit(cache=True, inline="always")
def _pumpable(levels: np.ndarray, pump: np.ndarray, side: int, most: float) -> float:
    """The fuel a side's pumps can deliver in a substep, summed in pump order."""
    o = 3 * side
    return (_deliverable(levels[_PUMP_ORDER[o]], pump[_PUMP_ORDER[o]], most)
            + _deliverable(levels[_PUMP_ORDER[o + 1]], pump[_PUMP_ORDER[o + 1]], most)) \
        + _deliverable(levels[_PUMP_ORDER[o + 2]], pump[_PUMP_ORDER[o + 2]], most)


@njit(cache=True)
def state_step(levels: np.ndarray, valves: np.ndarray, effects: np.ndarray, dt: float,
               out: np.ndarray) -> None:
    """One state's next levels into ``out`` (model.md's steps 1-4, in their order) under a
    scenario's ``effects`` (``faults.EFFECT_ROWS``). With no fault every multiplier is 1
    and every added term 0, so the doubles are those of the paper's model exactly.

    ``out`` may be ``levels`` itself (a substep in place, as ``state_period`` takes them):
    each level is read before it is written. The sides' totals are two scalars, not an
    array: an array was an allocation per substep, a third of a substep's time."""
    demand = ENGINE_DEMAND_RATE * dt
    most = 2 * demand
    pump = effects[PUMP]
    left, right = _pumpable(levels, pump, 0, most), _pumpable(levels, pump, 1, most)
    for side in range(2):
        own, other = (left, right) if side == 0 else (right, left)
        # Each side supplies its demand, or all it can deliver; a side that has its
        # demand also covers the other's deficit as far as it can (the four cases of
        # model.md, on the deliverable fuel).
        supply = min(own, max(demand, 2 * demand - other))
        # In pump order each tank gives what is still owed after the tanks before it, at
        # most what its pump delivers; a tank whose pump failed gives nothing.
        held = 0.0  # the side's running deliverable total, this tank included
        for k in range(3):
            tank = _PUMP_ORDER[3 * side + k]
            pumpable = _deliverable(levels[tank], pump[tank], most)
            held += pumpable
            owed = supply - (held - pumpable)
            out[tank] = levels[tank] - min(max(owed, 0.0), pumpable)
    flow_total, weighted = 0.0, 0.0
    for i in range(N_TANKS):
        flow = effects[FLOW, i] * (valves[i] * effects[GATE, i] + effects[FORCE, i])
        flow_total += flow
        weighted += flow * out[i]
    # The flow-weighted conduit mean; with no valve open, p = 0 (model.md).
    conduit = weighted / flow_total if flow_total > 0.0 else 0.0
    for i in range(N_TANKS):
        pumped = out[i]
        flow = effects[FLOW, i] * (valves[i] * effects[GATE, i] + effects[FORCE, i])
        nxt = pumped + flow * (conduit - pumped) * (dt / CONDUIT_RESISTANCE)
        out[i] = max(nxt - effects[DRAIN, i] * pumped * dt, 0.0)


@njit(cache=True)
def state_period(levels: np.ndarray, valves: np.ndarray, effects: np.ndarray, dt: float,
                 substeps: int, out: np.ndarray) -> int:
    """One state held at ``valves`` for up to ``substeps`` substeps of ``dt`` (a control
    period, model.md "Time"), its end into ``out``; the end test after every substep, so a
    state that ends within the period stops there. Returns the substeps taken. The
    substeps after the first run in place in ``out`` (no copy, no allocation: a look-ahead
    advances thousands of states a decision)."""
    pumps = effects[PUMP]
    state_step(levels, valves, effects, dt, out)
    if state_is_terminal(out, pumps):
        return 1
    for taken in range(2, substeps + 1):
        state_step(out, valves, effects, dt, out)
        if state_is_terminal(out, pumps):
            return taken
    return substeps


@njit(cache=True)
def segment(levels: np.ndarray, valves: np.ndarray, effects: np.ndarray, dt: float,
            series: np.ndarray) -> int:
    """The plant's substeps of ``dt`` from ``levels`` with ``valves`` held under constant
    ``effects``, each state into a row of ``series`` (as many rows as substeps asked for),
    the end test after every substep. Returns the substeps taken (it stops at the end)."""
    current = levels.copy()
    pumps = effects[PUMP]
    for i in range(series.shape[0]):
        state_step(current, valves, effects, dt, series[i])
        if state_is_terminal(series[i], pumps):
            return i + 1
        current[:] = series[i]
    return series.shape[0]


@guvectorize(["void(float64[:], float64[:])"], "(n)->()", cache=True)
def _imbalance(levels: np.ndarray, out: np.ndarray) -> None:
    out[0] = state_imbalance(levels)


@guvectorize(["void(float64[:], float64[:])"], "(n)->()", cache=True)
def _total_fuel(levels: np.ndarray, out: np.ndarray) -> None:
    out[0] = state_total(levels)


@guvectorize(["void(float64[:], float64[:], boolean[:])"], "(n),(n)->()", cache=True)
def _is_terminal(levels: np.ndarray, pumps: np.ndarray, out: np.ndarray) -> None:
    out[0] = state_is_terminal(levels, pumps)


@guvectorize(["void(float64[:], float64[:])"], "(n)->()", cache=True)
def _reward(next_levels: np.ndarray, out: np.ndarray) -> None:
    out[0] = state_reward(next_levels)


@guvectorize(["void(float64[:], int64[:])"], "(n)->()", cache=True)
def _hierarchy(levels: np.ndarray, out: np.ndarray) -> None:
    out[0] = state_hierarchy(levels)


@guvectorize(["void(float64[:], float64[:], float64[:, :], float64, float64[:])"],
             "(n),(n),(r,n),()->(n)", cache=True)
def _step(levels: np.ndarray, valves: np.ndarray, effects: np.ndarray, dt: float,
          out: np.ndarray) -> None:
    state_step(levels, valves, effects, dt, out)


@guvectorize(["void(float64[:], float64[:], float64[:, :], float64, int64, float64[:])"],
             "(n),(n),(r,n),(),()->(n)", cache=True)
def _period(levels: np.ndarray, valves: np.ndarray, effects: np.ndarray, dt: float, substeps: int,
            out: np.ndarray) -> None:
    state_period(levels, valves, effects, dt, substeps, out)


def imbalance(levels: npt.ArrayLike) -> np.ndarray:
    """The paper's distance map D: the magnitude of the moment about the centre line."""
    return _imbalance(np.asarray(levels, dtype=float))


def total_fuel(levels: npt.ArrayLike) -> np.ndarray:
    return _total_fuel(np.asarray(levels, dtype=float))


def is_terminal(levels: npt.ArrayLike, effects: npt.ArrayLike | None = None) -> np.ndarray:
    """The trial-end test: the fuel the working pumps can draw (all of it, with no pump
    failure in ``effects``: the authors' goal test) is at or below ``EMPTY_TOTAL``."""
    pumps = NOMINAL_EFFECTS[PUMP] if effects is None else np.asarray(effects)[..., PUMP, :]
    return _is_terminal(np.asarray(levels, dtype=float), pumps)


def reward(next_levels: npt.ArrayLike) -> np.ndarray:
    """R(s, s'): more fuel left and a smaller imbalance are both rewarded."""
    return _reward(np.asarray(next_levels, dtype=float))


def hierarchy(levels: npt.ArrayLike) -> np.ndarray:
    """H(s), the number of model steps an RL look-ahead action lasts at state s.

    The paper writes ``1 + log10(1 + D)``; the authors' implementation rounded the log
    term down, which makes H a whole number of steps of the discrete model. We do the same.
    """
    return _hierarchy(np.asarray(levels, dtype=float))


def step(levels: npt.ArrayLike, valves: npt.ArrayLike, effects: npt.ArrayLike | None = None,
         dt: float = 1.0) -> np.ndarray:
    """Levels after one step of duration ``dt`` with the valve configuration ``valves``
    commanded, under a scenario's ``effects`` (``Scenario.effects(step)``; ``None``: no
    fault). Conduit transfer and leak both act on the post-pump levels, applied together
    (model.md 3-4); stuck valves are forced whatever ``valves`` commands."""
    return _step(np.asarray(levels, dtype=float), np.asarray(valves, dtype=float),
                 NOMINAL_EFFECTS if effects is None else np.asarray(effects, dtype=float),
                 float(dt))


def period(levels: npt.ArrayLike, valves: npt.ArrayLike, effects: npt.ArrayLike | None = None,
           dt: float = 1.0, substeps: int = 1) -> np.ndarray:
    """Levels after a control period of ``substeps`` substeps of ``dt`` with ``valves``
    held (zero-order hold), each state stopping at the substep whose end passes the end
    test (model.md "Time"; ``substeps = 1`` is ``step``'s one substep). Broadcasts like
    ``step``: the look-ahead of a controller predicts one period ahead with this."""
    return _period(np.asarray(levels, dtype=float), np.asarray(valves, dtype=float),
                   NOMINAL_EFFECTS if effects is None else np.asarray(effects, dtype=float),
                   float(dt), int(substeps))


def initial_levels() -> np.ndarray:
    return np.full(N_TANKS, FULL_LEVEL)
