"""The C-130 six-tank fuel-transfer model of ``shared/docs/model.md``, with no ROS in it.

Every function takes levels of shape ``(..., 6)`` and valves of shape ``(..., 6)`` and
broadcasts over the leading axes, so a controller can advance the 64 actions from one
state, or a batch of states, in a single call. The plant node and every controller's
look-ahead call this same ``step``: the model the controllers predict with is the plant.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
_PUMP_ORDER_INVERSE = np.argsort(_PUMP_ORDER)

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


def imbalance(levels) -> np.ndarray:
    """The paper's distance map D: the magnitude of the moment about the centre line."""
    return np.abs(np.asarray(levels) @ MOMENT_ARMS)


def total_fuel(levels) -> np.ndarray:
    return np.asarray(levels).sum(axis=-1)


def is_terminal(levels) -> np.ndarray:
    """The trial-end (goal) test of the authors' implementation."""
    return total_fuel(levels) <= EMPTY_TOTAL


def reward(next_levels) -> np.ndarray:
    """R(s, s'): more fuel left and a smaller imbalance are both rewarded."""
    return total_fuel(next_levels) / (N_TANKS * FULL_LEVEL) + 1.0 / (1.0 + imbalance(next_levels))


def hierarchy(levels) -> np.ndarray:
    """H(s), the number of model steps an RL look-ahead action lasts at state s.

    The paper writes ``1 + log10(1 + D)``; the authors' implementation rounded the log
    term down, which makes H a whole number of steps of the discrete model. We do the same.
    """
    return 1 + np.floor(np.log10(1.0 + imbalance(levels))).astype(int)


def _pump(levels: np.ndarray, dt: float) -> np.ndarray:
    """Levels after the engines have drawn their demand (steps 1 and 2 of model.md)."""
    demand = ENGINE_DEMAND_RATE * dt
    sides = levels[..., _PUMP_ORDER].reshape(*levels.shape[:-1], 2, 3)
    totals = sides.sum(axis=-1)
    # Each side supplies its demand, or all it has; a side that has its demand also covers
    # the other's deficit as far as it can. The four cases of model.md in one expression:
    supply = np.minimum(totals, np.maximum(demand, 2 * demand - totals[..., ::-1]))
    # In pump order each tank gives what is still owed after the tanks before it.
    owed = supply[..., None] - (np.cumsum(sides, axis=-1) - sides)
    pumped = sides - np.clip(owed, 0.0, sides)
    return pumped.reshape(levels.shape)[..., _PUMP_ORDER_INVERSE]


def step(levels, valves, drain=None, dt: float = 1.0) -> np.ndarray:
    """Levels after one step of duration ``dt`` with the valve configuration ``valves``.

    ``drain`` is the per-tank leak rate (``Leak.drain``); ``None`` means no leak. Conduit
    transfer and leak both act on the post-pump levels, applied together (model.md 3-4).
    """
    valves = np.asarray(valves, dtype=float)
    levels = np.asarray(levels, dtype=float)
    if levels.shape != valves.shape:
        levels = np.broadcast_to(levels, np.broadcast_shapes(levels.shape, valves.shape))
    pumped = _pump(levels, dt)
    n_open = valves.sum(axis=-1, keepdims=True)
    # With no valve open the numerator is 0, and so is the conduit mean (model.md: p = 0).
    conduit = (valves * pumped).sum(axis=-1, keepdims=True) / np.maximum(n_open, 1.0)
    nxt = pumped + valves * (conduit - pumped) * (dt / CONDUIT_RESISTANCE)
    if drain is not None:
        nxt -= np.asarray(drain) * pumped * dt
    return np.maximum(nxt, 0.0, out=nxt)


def initial_levels() -> np.ndarray:
    return np.full(N_TANKS, FULL_LEVEL)
