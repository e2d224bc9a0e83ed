"""The model a controller predicts with: the plant's own ``model.step`` under the
diagnosed fault, plus, in the authors' process-noise semantics, the same multiplicative
noise inside the look-ahead. It counts every single-state step it takes."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from c130_fuel_sim import model
from c130_fuel_sim.plant import NoiseSpec


@dataclass
class PredictionModel:
    leak: model.Leak = model.NO_LEAK
    dt: float = 1.0
    noise: NoiseSpec = field(default_factory=NoiseSpec)
    rng: np.random.Generator = field(default_factory=np.random.default_rng)
    evaluations: int = 0

    def __post_init__(self):
        # A diagnosed leak is present now: the look-ahead drains it at every step. Both
        # attributes are read by the tree backup's compiled episodes too.
        self.drain = model.Leak(self.leak.fault, self.leak.leak_constant).drain()
        self.noisy = self.noise.mode == "process" and self.noise.sigma > 0

    def __call__(self, levels, valves) -> np.ndarray:
        """Next levels for a batch of states and valve configurations (broadcast)."""
        nxt = model.step(levels, valves, self.drain, self.dt)
        self.evaluations += nxt.size // model.N_TANKS
        if self.noisy:
            nxt = np.maximum(nxt * self.rng.normal(1.0, self.noise.sigma, nxt.shape), 0.0)
        return nxt
