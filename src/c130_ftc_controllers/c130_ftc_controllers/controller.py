"""What every controller shares: seeding, the diagnosis it predicts with, and the
account of what each decision cost. The baselines live here too: they are nothing else.

A controller sees only measured levels and the diagnosis. ``diagnose(scenario)`` hands it
a scenario whose faults are known from their onsets on (times); until a fault is known it
predicts without it. Whenever the model it predicts with changes (the first decision of a
trial, and each fault that becomes known) it calls ``on_new_model``: where the RL
controllers learn. A controller that cannot act on a scenario says why in ``refusal``,
and the node (or the in-process harness) refuses the trial with that line.

Time (model.md, "Time"): ``dt`` is the plant's substep and ``control_period`` the time
between decisions (a whole multiple of it; 0: one substep, the paper's one step a
decision). The model predicts one control period ahead in substeps, and one model
evaluation is one state advanced one control period. ``evaluation_budget`` (None: none)
is the most evaluations one decision may spend, its learning included; a controller says
what the least of its decisions needs (``least_decision``), and a budget below that is
refused at construction.
"""
from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from c130_fuel_sim import model
from c130_fuel_sim.plant import NoiseSpec, substeps_per_period

from .prediction import UNLIMITED, PredictionModel


@dataclass(frozen=True)
class Decision:
    action: int
    """Action number (``model.ACTIONS[action]`` are the valves)."""
    model_evaluations: int
    """Model evaluations (one state advanced one control period) this decision spent,
    learning included."""

    @property
    def valves(self) -> np.ndarray:
        return model.ACTIONS[self.action]


class Controller:
    """Base class: subclasses implement ``choose`` and, if they learn, ``on_new_model``."""

    name = "controller"

    def __init__(self, dt: float = 1.0, noise: NoiseSpec | None = None, seed: int = 0,
                 control_period: float = 0.0, evaluation_budget: int | None = None):
        self.dt = dt
        self.control_period = control_period or dt
        try:
            self.substeps = substeps_per_period(dt, self.control_period)
        except ValueError:
            raise ValueError(f"control_period {control_period!r} is not a whole multiple of "
                             f"dt {dt!r}") from None
        self.noise = noise or NoiseSpec()
        if self.noise.mode == "process" and self.noise.sigma > 0 and (
                dt != 1.0 or self.substeps != 1):
            raise ValueError("process noise (the authors' semantics) is defined at the "
                             "paper's period only: dt = control_period = 1")
        if evaluation_budget is not None and evaluation_budget < 0:
            raise ValueError(f"evaluation_budget must be 0 (none) or more, not "
                             f"{evaluation_budget}")
        self.evaluation_budget = evaluation_budget or None
        if self.evaluation_budget is not None:
            least, why = self.least_decision()
            if self.evaluation_budget < least:
                raise ValueError(f"evaluation_budget {evaluation_budget} is below what one "
                                 f"{self.name} decision needs: {least} model evaluations "
                                 f"({why})")
        self.reset(seed)

    def least_decision(self) -> tuple[int, str]:
        """The model evaluations the least of this controller's decisions needs, and why:
        the least budget it can honour. A controller that predicts nothing needs none."""
        return 0, "it predicts nothing"

    def reset(self, seed: int | Sequence[int]) -> None:
        """The initial state, with a generator seeded from ``seed`` (an int or a sequence
        of ints, e.g. (controller seed, trial seed))."""
        self.rng = np.random.default_rng(seed)
        self.diagnosis: model.Scenario = model.NO_FAULT
        self.predict: PredictionModel | None = None
        self.notes: set[str] = set()
        """What the controller has to say of how it acts (its node logs each once)."""

    def diagnose(self, scenario: model.Scenario) -> None:
        self.diagnosis = scenario

    def refusal(self, scenario: model.Scenario) -> str:
        """Why this controller cannot act on ``scenario`` ('' if it can)."""
        return ""

    def time(self, step_index: int) -> float:
        """The time of the measurement a decision answers: ``step_index`` control periods
        into the trial."""
        return step_index * self.control_period

    def known_fault(self, step_index: int) -> model.Scenario:
        """The tank and valve faults as the controller knows them at decision
        ``step_index`` (present from now on): what it predicts with."""
        return self.diagnosis.actuation().known_at(self.time(step_index))

    def act(self, measured: npt.ArrayLike, step_index: int) -> Decision:
        known = self.known_fault(step_index)
        if self.predict is None or self.predict.scenario != known:
            self.predict = self.prediction_model(known, self.rng)
            self._spent_before = 0  # the learning counts towards this decision
            self.on_new_model()
        else:
            self._spent_before = self.predict.evaluations
        action = self.choose(np.asarray(measured, dtype=float))
        return Decision(int(action), self.predict.evaluations - self._spent_before)

    def budget_left(self) -> int:
        """What the decision under way may still spend (``UNLIMITED`` with no budget)."""
        if self.evaluation_budget is None:
            return UNLIMITED
        return self.evaluation_budget - (self.prediction.evaluations - self._spent_before)

    @property
    def prediction(self) -> PredictionModel:
        """The model it predicts with now: there from its first decision on."""
        if self.predict is None:
            raise RuntimeError(f"{self.name} has no prediction model before its first act")
        return self.predict

    def prediction_model(self, known: model.Scenario,
                         rng: np.random.Generator) -> PredictionModel:
        """The model it predicts with under ``known``, drawing (process noise) from
        ``rng``."""
        return PredictionModel(known, self.dt, self.noise, rng, self.substeps)

    def policy(self, levels: np.ndarray, step_index: int,
               rng: np.random.Generator) -> np.ndarray:
        """The action it would choose at ``step_index`` from each of a batch of states
        (B, 6), as it stands now: what a forward simulation of the running controller (the
        prognoser's) asks, many states at once. It leaves the controller as it was: where
        it draws, it draws from ``rng``. This default asks a copy of the controller to act
        on each state in turn (a learner's copy learns as it acts); the built-in
        controllers answer the whole batch at once with the policy they have, learning
        nothing."""
        twin = copy.deepcopy(self)
        return np.array([twin.act(state, step_index).action for state in levels], dtype=int)

    def on_new_model(self) -> None:
        """Called when the prediction model changes; learners learn here."""

    def choose(self, measured: np.ndarray) -> int:
        raise NotImplementedError


class NoControl(Controller):
    """Every valve closed: the open-loop trial every other controller must beat."""

    name = "none"

    def choose(self, measured: np.ndarray) -> int:
        return 0

    def policy(self, levels: np.ndarray, step_index: int,
               rng: np.random.Generator) -> np.ndarray:
        return np.zeros(len(levels), dtype=int)


class AllOpen(Controller):
    """Every valve open. Greedy action selection on the paper's linear Q opens valve i
    exactly when w_i > 0, whatever the state: with all weights positive the RL controllers
    are this fixed configuration, so they must be compared with it."""

    name = "all_open"

    def choose(self, measured: np.ndarray) -> int:
        return len(model.ACTIONS) - 1

    def policy(self, levels: np.ndarray, step_index: int,
               rng: np.random.Generator) -> np.ndarray:
        return np.full(len(levels), len(model.ACTIONS) - 1)


class RandomValves(Controller):
    """A valve configuration drawn uniformly at every step."""

    name = "random"

    def choose(self, measured: np.ndarray) -> int:
        return int(self.rng.integers(len(model.ACTIONS)))

    def policy(self, levels: np.ndarray, step_index: int,
               rng: np.random.Generator) -> np.ndarray:
        return rng.integers(len(model.ACTIONS), size=len(levels))


def trial_seed(controller_seed: int, plant_seed: int) -> list[int]:
    """The seed a controller resets with for a trial: new every trial, the same for the
    same trial whether it runs through DDS or in-process."""
    return [int(controller_seed), int(plant_seed)]
