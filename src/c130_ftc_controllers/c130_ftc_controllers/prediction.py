"""The model a controller predicts with: the plant's own model under the diagnosed scenario
(its tank and valve faults, present now: a stuck valve is forced in the look-ahead, a
failed pump feeds nothing), one control period ahead in the plant's substeps
(``model.period``: the valves held, the end test after every substep), plus, in the
authors' process-noise semantics, the same multiplicative noise inside the look-ahead. It
counts its model evaluations: one state advanced one control period is one. Sensor faults
are not in it: they change what is measured, not what happens, and a controller acts on
the levels it is shown (the estimator corrects them)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from c130_fuel_sim import model
from c130_fuel_sim.plant import NoiseSpec

#: What a decision may spend with no evaluation budget (the compiled episodes take an int).
UNLIMITED = int(np.iinfo(np.int64).max)


@dataclass
class PredictionModel:
    scenario: model.Scenario = model.NO_FAULT
    """The faults the controller knows of, present from now on."""
    dt: float = 1.0
    """The substep (the plant's ``plant_dt``)."""
    noise: NoiseSpec = field(default_factory=NoiseSpec)
    rng: np.random.Generator = field(default_factory=np.random.default_rng)
    substeps: int = 1
    """Substeps of ``dt`` a control period holds (1: the paper's one step a decision)."""
    evaluations: int = 0

    def __post_init__(self) -> None:
        # These attributes are read by the tree backup's compiled episodes too.
        self.effects = self.scenario.known_at(0).effects(0)
        self.noisy = self.noise.mode == "process" and self.noise.sigma > 0

    @property
    def period(self) -> float:
        """The control period it predicts ahead (time)."""
        return self.dt * self.substeps

    def __call__(self, levels: npt.ArrayLike, valves: npt.ArrayLike) -> np.ndarray:
        """Levels one control period on, for a batch of states and valve configurations
        (broadcast), each held for the period or until the state ends."""
        nxt = model.period(levels, valves, self.effects, self.dt, self.substeps)
        self.evaluations += nxt.size // model.N_TANKS
        if self.noisy:
            nxt = np.maximum(nxt * self.rng.normal(1.0, self.noise.sigma, nxt.shape), 0.0)
        return nxt

    def ended(self, levels: npt.ArrayLike) -> np.ndarray:
        """The trial-end test of each state under the known faults (a failed pump's fuel
        cannot feed the engines)."""
        return model.is_terminal(levels, self.effects)
