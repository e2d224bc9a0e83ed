"""Model predictive control, the paper's Algorithm 1: a breadth-first search over valve
configurations to horizon N with cost D, applying the first action on the path to the
lowest-imbalance state found.

Horizon N counts look-ahead steps: N = 1 advances the 64 actions from the current state
once (64 model evaluations), which is what makes the paper's "MP and online RL sampled
the same number of states" hold at Table 1's parameters. With density rho, each expanded
state advances ceil(64 rho) actions drawn at random without replacement (kept in action
order, so ties go to the lower action number as they do at rho = 1). States found at
the goal (trial end) are not expanded.

Repeated states are dropped level by level, vectorised, as Algorithm 1's Visited set does,
with one refinement that changes no decision: a state is identified by its levels alone.
The dynamics depend on the levels and the action applied, never on the valves the state
was reached with, so two nodes with equal levels have the same subtree; the later one
(in breadth-first order) has an equal D, so it can never be the strict new minimum, and
each of its children repeats one of the earlier node's. Dropping it saves those model
evaluations (many: every configuration whose open tanks are level moves no fuel).
The search still grows about 50-fold per level: N = 3 takes up to 0.13 s a decision here,
N = 4 eight seconds and 1 GB (bench/controllers.py measures N = 1 to 4), so the node's
``horizon`` parameter stops at ``MAX_HORIZON``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from c130_fuel_sim import model

from .controller import Controller

#: The deepest search a node may run: N = 4 needs seconds and gigabytes per decision.
MAX_HORIZON = 3


@dataclass(frozen=True)
class MpcConfig:
    horizon: int = 1
    """N: how many steps ahead the search looks."""
    density: float = 1.0
    """rho: the fraction of the 64 actions advanced at each expansion (rounded up)."""

    def __post_init__(self):
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, not {self.horizon}")
        if not 0 < self.density <= 1:
            raise ValueError(f"density must be in (0, 1], not {self.density}")

    @property
    def actions_per_expansion(self) -> int:
        return math.ceil(len(model.ACTIONS) * self.density - 1e-9)


def sampled_actions(n_states: int, config: MpcConfig, rng: np.random.Generator) -> np.ndarray:
    """(n_states, k) action numbers, a random subset of k = ceil(64 rho) per state."""
    k = config.actions_per_expansion
    if k == len(model.ACTIONS):
        return np.broadcast_to(np.arange(k), (n_states, k))
    subsets = np.argsort(rng.random((n_states, len(model.ACTIONS))), axis=1)[:, :k]
    return np.sort(subsets, axis=1)


def _first_occurrences(keys: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """Mask of the rows of ``keys`` (n, 6) that are in neither ``seen`` nor earlier rows."""
    rows = np.ascontiguousarray(keys).view(np.dtype((np.void, keys.itemsize * keys.shape[1])))
    rows = rows.ravel()
    _, first = np.unique(rows, return_index=True)
    new = np.zeros(len(rows), dtype=bool)
    new[first] = True
    if len(seen):
        new &= ~np.isin(rows, seen)
    return new


def plan(levels, predict, config: MpcConfig, rng: np.random.Generator) -> int:
    """The action number to apply now from ``levels``, by Algorithm 1."""
    frontier = np.asarray(levels, dtype=float)[None, :]
    first_actions = np.zeros(1, dtype=int)
    visited = frontier.view(np.dtype((np.void, frontier.itemsize * model.N_TANKS))).ravel()
    best_distance, best_first = math.inf, 0
    for depth in range(1, config.horizon + 1):
        actions = sampled_actions(len(frontier), config, rng)
        children = predict(frontier[:, None, :], model.ACTIONS[actions]).reshape(-1, model.N_TANKS)
        firsts = actions.reshape(-1) if depth == 1 else np.repeat(first_actions, actions.shape[1])
        if depth < config.horizon:  # the last level is never expanded: nothing to drop
            new = _first_occurrences(children, visited)
            children, firsts = children[new], firsts[new]
            visited = np.concatenate([visited, children.view(visited.dtype).ravel()])
        if len(children) == 0:  # no action changes anything (every tank empty): no choice
            break
        distances = model.imbalance(children)
        i = int(np.argmin(distances))  # the first of the lowest, in breadth-first order
        if distances[i] < best_distance:
            best_distance, best_first = distances[i], int(firsts[i])
        expand = ~predict.ended(children)
        frontier, first_actions = children[expand], firsts[expand]
        if len(frontier) == 0:
            break
    return best_first


class MpcController(Controller):
    name = "mpc"

    def __init__(self, config: MpcConfig = MpcConfig(), **kwargs):
        self.config = config
        super().__init__(**kwargs)

    def choose(self, measured):
        return plan(measured, self.predict, self.config, self.rng)
