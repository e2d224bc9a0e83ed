"""The fuel system as a description, without its equations: tanks and valves, the
constants of ``shared/docs/model.md``, the 64 valve actions and the sensor noise (the
faults are ``faults``). numpy only: the topic contract, the parameter tables and the
nodes that compute nothing (the recorder, the fault injector) read these, and importing
the compiled equations (``model``, numba) cost each such process ~0.3 s of CPU at start-up.
``model`` and ``plant`` re-export every name, which is where users find them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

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

#: All 64 valve configurations. Action ``a`` opens valve ``i`` when bit ``5 - i`` of ``a``
#: is set, so V1 is the most significant bit: action 0 closes every valve, 63 opens all.
ACTIONS = ((np.arange(64)[:, None] >> np.arange(5, -1, -1)) & 1).astype(float)


def action_index(valves: npt.ArrayLike) -> np.ndarray:
    """The action number of each valve configuration (inverse of ``ACTIONS``)."""
    bits = np.asarray(valves).astype(int)
    return bits @ (1 << np.arange(5, -1, -1))


NOISE_MODES = ("sensor", "process")


@dataclass(frozen=True)
class NoiseSpec:
    """Multiplicative Gaussian noise ``L * g`` with ``g ~ Normal(1, sigma)`` per tank.

    ``sensor`` (the paper's text) perturbs only what is published; ``process`` (the
    authors' implementation) perturbs the true state after every step.
    """

    sigma: float = 0.0
    mode: str = "sensor"

    def __post_init__(self) -> None:
        if not self.sigma >= 0:
            raise ValueError(f"noise sigma must be >= 0, not {self.sigma}")
        if self.mode not in NOISE_MODES:
            raise ValueError(f"noise mode must be one of {NOISE_MODES}, not {self.mode!r}")
