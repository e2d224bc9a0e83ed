"""Model predictive control, the paper's Algorithm 1: a breadth-first search over valve
configurations to horizon N with cost D, applying the first action on the path to the
lowest-imbalance state found.

Horizon N counts look-ahead control periods: N = 1 advances the 64 actions from the
current state one period (64 model evaluations), which is what makes the paper's "MP and
online RL sampled the same number of states" hold at Table 1's parameters. With density
rho, each expanded state advances ceil(64 rho) actions drawn at random without
replacement. States found at the goal (trial end) are not expanded.

The decision follows model.md's tie rule: with the paper's cost (``lowest``) each first
action costs the lowest D found on any path that starts with it, at any depth, and
``ties.lowest`` picks among those costs (equal within 1e-9, the lowest action number
wins). Several equal-best states are then decided by their first actions, not by which
one the search met first nor by the last bits of their sums. The ``path`` cost scores
each path by the worst D along it (the states its actions lead to, the goal or the last
level searched ending it) and a first action by its best path: a deeper search then
never trades the next periods for a balanced state further out, which the paper's cost
does (on leaks N = 2 does worse than N = 1 with it).

Repeated states are dropped level by level, vectorised, as Algorithm 1's Visited set does,
with one refinement that changes no decision: a state is identified by its levels alone.
The dynamics depend on the levels and the action applied, never on the valves the state
was reached with, so two nodes of one level with equal levels have the same subtree. The
first is kept, and its first action is the lower (a level is in the order of its first
actions), so it wins every tie the other could; the other's own D still counts for its
first action, and dropping it saves the model evaluations of its subtree (many: every
configuration whose open tanks are level moves no fuel). Under the path cost the other
keeps its own path to the kept one's subtree (the subtree's value, the best worst D
below, is the same for both). No state repeats across levels: every period before the
goal feeds the engines, so the noiseless model's total falls from level to level (with
process noise a repeat has probability 0).

An evaluation budget makes the search anytime: it searches to its horizon N (the budget
must cover N levels with no repeat, ``MpcConfig.worst_case``), then deepens level after
level, whole levels only, while the next level's evaluations (its states times the
actions an expansion advances, known before it is advanced) fit in what is left, and
decides on what it found. A level is never cut: a part of one would hand the first
actions searched first a deeper look than the others.

The search still grows about 50-fold per level: N = 3 takes about 21 ms a decision here,
N = 4 two seconds and 0.9 GB (bench/controllers.py measures N = 1 to 4), so the node's
``horizon`` parameter stops at ``MAX_HORIZON``; a budget bounds a deeper search's time
and memory instead.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from c130_fuel_sim import model, ties

from .controller import Controller
from .prediction import PredictionModel

#: The deepest search a node may run without a budget: N = 4 needs seconds and most of a
#: gigabyte per decision.
MAX_HORIZON = 3
MPC_COSTS = ("lowest", "path")


@dataclass(frozen=True)
class MpcConfig:
    horizon: int = 1
    """N: how many control periods ahead the search looks (at least, with a budget)."""
    density: float = 1.0
    """rho: the fraction of the 64 actions advanced at each expansion (rounded up)."""
    cost: str = "lowest"
    """lowest: a first action costs the lowest D on any path from it (the paper's); path:
    the lowest, over its paths, of the worst D along the path."""

    def __post_init__(self) -> None:
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, not {self.horizon}")
        if not 0 < self.density <= 1:
            raise ValueError(f"density must be in (0, 1], not {self.density}")
        if self.cost not in MPC_COSTS:
            raise ValueError(f"mpc_cost must be one of {', '.join(MPC_COSTS)}, not "
                             f"{self.cost!r}")

    @property
    def actions_per_expansion(self) -> int:
        return math.ceil(len(model.ACTIONS) * self.density - 1e-9)

    @property
    def worst_case(self) -> int:
        """The most evaluations the search to the horizon spends: no repeated state, none
        at the goal."""
        k = self.actions_per_expansion
        return sum(k ** depth for depth in range(1, self.horizon + 1))


def sampled_actions(n_states: int, config: MpcConfig, rng: np.random.Generator) -> np.ndarray:
    """(n_states, k) action numbers, a random subset of k = ceil(64 rho) per state."""
    k = config.actions_per_expansion
    if k == len(model.ACTIONS):
        return np.broadcast_to(np.arange(k), (n_states, k))
    subsets = np.argsort(rng.random((n_states, len(model.ACTIONS))), axis=1)[:, :k]
    return np.sort(subsets, axis=1)


def _representatives(keys: np.ndarray) -> np.ndarray:
    """For each row of ``keys`` (n, 6), the first row equal to it (itself if none before)."""
    rows = np.ascontiguousarray(keys).view(np.dtype((np.void, keys.itemsize * keys.shape[1])))
    _, first, inverse = np.unique(rows.ravel(), return_index=True, return_inverse=True)
    return first[inverse.ravel()]


def plan(levels: np.ndarray, predict: PredictionModel, config: MpcConfig, rng: np.random.Generator,
         budget: int | None = None) -> int:
    """The action number to apply now from ``levels``, by Algorithm 1; with a ``budget``
    (model evaluations), as deep as whole levels of the search fit in it."""
    k = config.actions_per_expansion
    frontier = np.asarray(levels, dtype=float)[None, :]
    firsts = np.zeros(1, dtype=int)  # each frontier state's first action, as a position
    # per level: the children's D, and where each child's subtree is expanded (a position
    # in the next frontier; -1: not expanded); the path cost is read back from it
    tree: list[list] = []
    spent, depth = 0, 0
    while True:
        depth += 1
        actions = sampled_actions(len(frontier), config, rng)
        start = (depth - 1) * predict.period  # a growing fault as grown as it will be then
        children = predict(frontier[:, None, :], model.ACTIONS[actions], start).reshape(
            -1, model.N_TANKS)
        spent += len(children)
        distances = model.imbalance(children)
        if depth == 1:  # the first actions, in action order, and the lowest D of each so far
            first_actions, lowest, child_firsts = actions[0], distances.copy(), np.arange(k)
        else:
            np.minimum.at(lowest, firsts, distances.reshape(-1, k).min(axis=1))
            child_firsts = np.repeat(firsts, k)
        tree.append([distances, None])
        if depth >= config.horizon and budget is None:  # the last level is never expanded
            break
        representative = _representatives(children)
        kept = np.flatnonzero(representative == np.arange(len(children)))
        expand = kept[~predict.ended(children[kept], start)]
        if len(expand) == 0 or (budget is not None and depth >= config.horizon
                                and spent + len(expand) * k > budget):
            break
        position = np.full(len(children), -1)
        position[expand] = np.arange(len(expand))
        tree[-1][1] = position[representative]
        frontier, firsts = children[expand], child_firsts[expand]
    costs = lowest if config.cost == "lowest" else path_costs(tree, k)
    return int(first_actions[ties.lowest(costs)])


def path_costs(tree: list, k: int) -> np.ndarray:
    """Each first action's cost under the path cost, read back from the deepest level: a
    state's value is the worst of its own D and the best value among its children (its D
    alone where it was not expanded); a first action costs its child's value."""
    value = tree[-1][0]
    for distances, link in reversed(tree[:-1]):
        below = value.reshape(-1, k).min(axis=1)  # the best child of each expanded state
        value = distances.copy()
        expanded = link >= 0
        value[expanded] = np.maximum(distances[expanded], below[link[expanded]])
    return value


class MpcController(Controller):
    name = "mpc"

    def __init__(self, config: MpcConfig = MpcConfig(), **kwargs: Any) -> None:
        self.config = config
        super().__init__(**kwargs)

    def least_decision(self) -> tuple[int, str]:
        c = self.config
        k = c.actions_per_expansion
        return c.worst_case, (f"horizon {c.horizon} at density {c.density:g} with no "
                              "repeated state: " + " + ".join(
                                  str(k ** depth) for depth in range(1, c.horizon + 1)))

    def choose(self, measured: np.ndarray) -> int:
        budget = None if self.evaluation_budget is None else self.budget_left()
        return plan(measured, self.prediction, self.config, self.rng, budget)

    def policy(self, levels: np.ndarray, step_index: int,
               rng: np.random.Generator) -> np.ndarray:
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
