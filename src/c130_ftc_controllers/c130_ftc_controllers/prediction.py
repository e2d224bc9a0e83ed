"""The model a controller predicts with: the plant's own model under the diagnosed scenario
(its tank and valve faults, present now: a stuck valve is forced in the look-ahead, a
failed pump feeds nothing), one control period ahead in the plant's substeps
(``model.period``: the valves held, the end test after every substep), plus, in the
authors' process-noise semantics, the same multiplicative noise inside the look-ahead. It
counts its model evaluations: one state advanced one control period is one. Sensor faults
are not in it: they change what is measured, not what happens, and a controller acts on
the levels it is shown (the estimator corrects them).

A fault that is still growing (a ramp the diagnosis names) grows in the prediction as it
will in the plant: each substep under the effects of the time it starts at, the periods
further ahead (``start``, MPC's deeper levels) as far grown as they will be then. A period
of one substep, or one in which no fault grows, keeps the one compiled call of
``model.period``. The tree
backup's compiled episodes read ``effects`` alone: its look-ahead holds a growing fault at
its size at the decision."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from c130_fuel_sim import faults, model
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
        self._known = self.scenario.known_at(0)
        self.effects = self._known.effects(0)
        self.noisy = self.noise.mode == "process" and self.noise.sigma > 0
        # the time from which no fault grows any more (0: none grows)
        self._grown_at = max([0.0, *(f.onset + f.ramp for f in self._known.faults if f.ramp)])

    def _grows(self, start: float) -> bool:
        """Whether a fault grows in the period that starts ``start`` from now."""
        return start < self._grown_at - faults.TIME_TOLERANCE

    @property
    def period(self) -> float:
        """The control period it predicts ahead (time)."""
        return self.dt * self.substeps

    def __call__(self, levels: npt.ArrayLike, valves: npt.ArrayLike,
                 start: float = 0.0) -> np.ndarray:
        """Levels one control period on, for a batch of states and valve configurations
        (broadcast), each held for the period or until the state ends; the period starts
        ``start`` (time) from now."""
        if self.substeps > 1 and self._grows(start):
            nxt = self._growing_period(np.asarray(levels, dtype=float),
                                       np.asarray(valves, dtype=float), start)
        else:
            nxt = model.period(levels, valves, self.effects_at(start), self.dt,
                               self.substeps)
        self.evaluations += nxt.size // model.N_TANKS
        if self.noisy:
            nxt = np.maximum(nxt * self.rng.normal(1.0, self.noise.sigma, nxt.shape), 0.0)
        return nxt

    def effects_at(self, time: float) -> np.ndarray:
        """The effects of the substep that starts ``time`` from now."""
        return self.effects if time == 0.0 or not self._grows(0.0) else \
            self._known.effects(time)

    def _growing_period(self, levels: np.ndarray, valves: np.ndarray,
                        start: float) -> np.ndarray:
        """``model.period`` substep by substep, each under its own effects: a state stops
        at the substep whose end passes that substep's end test, as there."""
        state = np.broadcast_to(levels, np.broadcast_shapes(levels.shape, valves.shape))
        ended = np.zeros(state.shape[:-1], dtype=bool)
        for substep in range(self.substeps):
            effects = self.effects_at(start + substep * self.dt)
            state = np.where(ended[..., None], state, model.step(state, valves, effects,
                                                                 self.dt))
            ended |= model.is_terminal(state, effects)
        return state

    def ended(self, levels: npt.ArrayLike, start: float = 0.0) -> np.ndarray:
        """The trial-end test of each state at the end of the period that starts ``start``
        from now, under the faults known then (a failed pump's fuel cannot feed the
        engines)."""
        return model.is_terminal(levels, self.effects_at(
            start + (self.substeps - 1) * self.dt))
