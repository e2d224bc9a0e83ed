"""Model predictive control, the paper's Algorithm 1: a breadth-first search over valve
configurations to horizon N with cost D, applying the first action on the path to the
lowest-imbalance state found.

Horizon N counts look-ahead steps: N = 1 advances the 64 actions from the current state
once (64 model evaluations), which is what makes the paper's "MP and online RL sampled
the same number of states" hold at Table 1's parameters. With density rho, each expanded
state advances ceil(64 rho) actions drawn at random without replacement. States found at
the goal (trial end) are not expanded.

The decision follows model.md's tie rule: each first action costs the lowest D found on
any path that starts with it, at any depth, and ``ties.lowest`` picks among those costs
(equal within 1e-9, the lowest action number wins). Several equal-best states are then
decided by their first actions, not by which one the search met first nor by the last
bits of their sums.

Repeated states are dropped level by level, vectorised, as Algorithm 1's Visited set does,
with one refinement that changes no decision: a state is identified by its levels alone.
The dynamics depend on the levels and the action applied, never on the valves the state
was reached with, so two nodes of one level with equal levels have the same subtree. The
first is kept, and its first action is the lower (a level is in the order of its first
actions), so it wins every tie the other could; the other's own D still counts for its
first action, and dropping it saves the model evaluations of its subtree (many: every
configuration whose open tanks are level moves no fuel). No state repeats across levels:
every step before the goal feeds the engines, so the noiseless model's total falls from
level to level (with process noise a repeat has probability 0).

The search still grows about 50-fold per level: N = 3 takes up to 0.13 s a decision here,
N = 4 eight seconds and 1 GB (bench/controllers.py measures N = 1 to 4), so the node's
``horizon`` parameter stops at ``MAX_HORIZON``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from c130_fuel_sim import model, ties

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


def _first_occurrences(keys: np.ndarray) -> np.ndarray:
    """Mask of the rows of ``keys`` (n, 6) that equal no earlier row."""
    rows = np.ascontiguousarray(keys).view(np.dtype((np.void, keys.itemsize * keys.shape[1])))
    _, first = np.unique(rows.ravel(), return_index=True)
    new = np.zeros(len(keys), dtype=bool)
    new[first] = True
    return new


def plan(levels, predict, config: MpcConfig, rng: np.random.Generator) -> int:
    """The action number to apply now from ``levels``, by Algorithm 1."""
    frontier = np.asarray(levels, dtype=float)[None, :]
    frontier_firsts = np.zeros(1, dtype=int)  # each one's first action, as a position
    for depth in range(1, config.horizon + 1):
        actions = sampled_actions(len(frontier), config, rng)
        children = predict(frontier[:, None, :], model.ACTIONS[actions])
        distances = model.imbalance(children)  # (frontier, actions)
        if depth == 1:  # the first actions, in action order, and the lowest D of each so far
            first_actions, costs = actions[0], distances[0]
        else:
            np.minimum.at(costs, frontier_firsts, distances.min(axis=1))
        if depth == config.horizon:  # the last level is never expanded
            break
        children = children.reshape(-1, model.N_TANKS)
        firsts = (np.arange(len(first_actions)) if depth == 1
                  else np.repeat(frontier_firsts, actions.shape[1]))
        new = _first_occurrences(children)
        expand = np.flatnonzero(new)[~predict.ended(children[new])]
        if len(expand) == 0:
            break
        frontier, frontier_firsts = children[expand], firsts[expand]
    return int(first_actions[ties.lowest(costs)])


class MpcController(Controller):
    name = "mpc"

    def __init__(self, config: MpcConfig = MpcConfig(), **kwargs):
        self.config = config
        super().__init__(**kwargs)

    def choose(self, measured):
        return plan(measured, self.predict, self.config, self.rng)

    def policy(self, levels, step_index, rng):
        """Algorithm 1 from each state; at N = 1 one model call for the whole batch (each
        state's decision is ``plan``'s, value for value: the kernels compute a state alike
        in any batch)."""
        predict = self.prediction_model(self.known_fault(step_index), rng)
        levels = np.asarray(levels, dtype=float)
        if self.config.horizon > 1:
            return np.array([plan(state, predict, self.config, rng) for state in levels])
        if self.config.actions_per_expansion == len(model.ACTIONS):
            return ties.lowest_each(model.imbalance(predict(levels[:, None, :], model.ACTIONS)))
        actions = sampled_actions(len(levels), self.config, rng)
        costs = model.imbalance(predict(levels[:, None, :], model.ACTIONS[actions]))
        return np.take_along_axis(actions, ties.lowest_each(costs)[:, None], axis=1)[:, 0]
