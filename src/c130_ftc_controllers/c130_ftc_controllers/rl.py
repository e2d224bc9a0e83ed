"""The paper's two RL controllers on top of the tree backup (Algorithms 3 and 4).

Both learn at start-up on every new prediction model (a new diagnosis, and the first
decision of a trial) from episodes started at states sampled from the grid of the
authors' implementation, then act greedily on Q. Online RL also explores as it goes.

With an evaluation budget the start-up learning runs its episodes as far as the budget of
the decision it happens in goes (``run_episodes``), and online RL explores only when the
64 neighbours fit in what is left, its episodes then as far as the rest goes. Offline RL
spends nothing after its learning: a budget above what that learning takes changes
nothing.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from c130_fuel_sim import model

from .controller import Controller
from .tree_backup import (
    LONGEST_ACTION,
    TreeBackupConfig,
    action_periods,
    greedy_action,
    greedy_actions,
    initial_weights,
    run_episodes,
)

#: The start-up grid: levels in {20, 40, 60, 80, 100} per tank times all 64 valve
#: settings, 5^6 * 64 = 10^6 states.
GRID_LEVELS = np.array([20.0, 40.0, 60.0, 80.0, 100.0])
GRID_SIZE = len(GRID_LEVELS) ** model.N_TANKS * len(model.ACTIONS)


def grid_start_indices(coverage: float, rng: np.random.Generator) -> np.ndarray:
    """round(coverage * 10^6) distinct grid states (numbers 0 .. 10^6 - 1), drawn without
    replacement: state g has levels number g // 64 and valves g % 64."""
    return rng.choice(GRID_SIZE, size=max(1, round(coverage * GRID_SIZE)), replace=False)


def grid_start_states(coverage: float, rng: np.random.Generator) -> np.ndarray:
    """Levels of the grid states ``grid_start_indices`` draws.

    The valve part of a grid state is drawn but has no effect: phi and the dynamics both
    depend on the action's valves, never on the state's, so only the levels are returned
    (two distinct grid states may share them).
    """
    levels = grid_start_indices(coverage, rng) // len(model.ACTIONS)
    digits = (levels[:, None] // len(GRID_LEVELS) ** np.arange(model.N_TANKS)) % len(GRID_LEVELS)
    return GRID_LEVELS[digits]


@dataclass(frozen=True)
class StartupConfig:
    coverage: float = 1e-4
    """Fraction of the 10^6 grid states an episode starts from (1e-4: 100 episodes)."""

    def __post_init__(self) -> None:
        if not 0 < self.coverage <= 1:
            raise ValueError(f"coverage must be in (0, 1], not {self.coverage}")


class OfflineRL(Controller):
    """Algorithm 3: learn once per prediction model, deep and dense; then act greedily."""

    name = "offline_rl"

    def __init__(self, learning: TreeBackupConfig = TreeBackupConfig(depth=30, lookahead=10),
                 startup: StartupConfig = StartupConfig(), **kwargs: Any) -> None:
        self.learning, self.startup = learning, startup
        super().__init__(**kwargs)

    def reset(self, seed: int | Sequence[int]) -> None:
        super().reset(seed)
        self.weights = initial_weights()

    def on_new_model(self) -> None:
        """Relearn from scratch, as the paper does on every new fault."""
        self.weights = initial_weights()
        self.learn(grid_start_states(self.startup.coverage, self.rng))

    def least_decision(self) -> tuple[int, str]:
        periods = action_periods(LONGEST_ACTION, self.control_period)
        return periods, (f"its learning's longest look-ahead action, H = {LONGEST_ACTION} "
                         f"time units: {periods} control period{'s' * (periods != 1)}")

    def learn(self, starts: np.ndarray) -> None:
        run_episodes(self.weights, starts, self.prediction, self.learning, self.rng,
                     budget=self.budget_left())

    def choose(self, measured: np.ndarray) -> int:
        return greedy_action(self.weights, measured)

    def policy(self, levels: np.ndarray, step_index: int,
               rng: np.random.Generator) -> np.ndarray:
        """Greedy on the weights learnt so far (online RL's policy too: a forward
        simulation does not foresee what it will learn)."""
        return greedy_actions(self.weights, levels)


@dataclass(frozen=True)
class ExplorationConfig:
    epsilon: float = 0.4
    """Probability that a step explores before it acts."""
    density: float = 0.5
    """rho: probability that each of the 64 neighbouring states starts an episode."""
    on_new_fault: str = "restart"
    """restart: a new diagnosis resets the weights before start-up learning (the paper:
    a new value function is estimated every time a fault occurs); continue: start-up
    learning goes on from the weights learned so far."""

    def __post_init__(self) -> None:
        if not 0 <= self.epsilon <= 1:
            raise ValueError(f"epsilon must be in [0, 1], not {self.epsilon}")
        if not 0 <= self.density <= 1:
            raise ValueError(f"density must be in [0, 1], not {self.density}")
        if self.on_new_fault not in ("restart", "continue"):
            raise ValueError(f"on_new_fault must be restart or continue, not {self.on_new_fault!r}")


class OnlineRL(OfflineRL):
    """Algorithm 4: the same start-up learning, then at every step, with probability
    epsilon, an episode from each neighbouring state kept with probability rho."""

    name = "online_rl"

    def __init__(self, learning: TreeBackupConfig = TreeBackupConfig(depth=5, lookahead=5),
                 startup: StartupConfig = StartupConfig(),
                 exploration: ExplorationConfig = ExplorationConfig(),
                 **kwargs: Any) -> None:
        self.exploration = exploration
        super().__init__(learning, startup, **kwargs)

    def on_new_model(self) -> None:
        if self.exploration.on_new_fault == "restart":
            self.weights = initial_weights()
        self.learn(grid_start_states(self.startup.coverage, self.rng))

    def least_decision(self) -> tuple[int, str]:
        periods, why = super().least_decision()
        return len(model.ACTIONS) + periods, f"an exploring step's 64 neighbours and {why}"

    def choose(self, measured: np.ndarray) -> int:
        if self.rng.random() < self.exploration.epsilon \
                and self.budget_left() >= len(model.ACTIONS):
            neighbours = self.prediction(measured, model.ACTIONS)
            kept = self.rng.random(len(neighbours)) < self.exploration.density
            if kept.any():
                self.learn(neighbours[kept])
        return greedy_action(self.weights, measured)
