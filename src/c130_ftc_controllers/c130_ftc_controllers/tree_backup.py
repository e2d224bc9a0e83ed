"""Variable n-step tree backup, the paper's Algorithm 2, on the paper's linear value
function ``Q(s, a) = w . phi(s, a)``, ``phi = [T1 (1 + V1) / 200, ..., T4 (1 + V4) / 200, 1]``.

Episodes run one after another by default, as Algorithm 3 calls them: each starts from
the weights the one before it left. ``episode_order = "batched"`` runs them side by side
instead (time-major): at each step t every live episode advances, then the updates of the
episodes whose tau = t - n + 1 has come are applied to the shared weights one after
another, in episode order. One model call then advances all of them, but an episode no
longer learns from the ones before it, so it learns something else (README: what that
does to the paper's numbers).

Two readings of the pseudo-code, made explicit:
- the return starts from the stored Q(s_tau, a_tau) (the paper's "G <- Q_t" is that value
  when n = 1, and the n-step return formula above the algorithm says so);
- an action lasts H(s_t) model steps, or fewer if the goal test holds on the way.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from c130_fuel_sim import model

N_FEATURES = model.N_TANKS + 1
N_ACTIONS = len(model.ACTIONS)
EPISODE_ORDERS = ("sequential", "batched")


@dataclass(frozen=True)
class TreeBackupConfig:
    alpha: float = 0.1
    """Learning rate of the gradient step."""
    gamma: float = 0.75
    """Discount of later rewards."""
    depth: int = 5
    """d: the most actions an episode takes."""
    lookahead: int = 5
    """n: how many steps ahead each return looks before it backs up Q."""
    episode_order: str = "sequential"
    """sequential: each episode from the weights the previous one left (Algorithm 3);
    batched: all episodes side by side, time-major."""

    def __post_init__(self):
        if not 0 <= self.alpha <= 1:
            raise ValueError(f"alpha must be in [0, 1], not {self.alpha}")
        if not 0 <= self.gamma <= 1:
            raise ValueError(f"gamma must be in [0, 1], not {self.gamma}")
        if self.depth < 1:
            raise ValueError(f"depth must be >= 1, not {self.depth}")
        if not 1 <= self.lookahead <= self.depth:
            raise ValueError(f"lookahead must be in [1, depth = {self.depth}] (an episode "
                             f"cut at depth d before n steps never updates), not {self.lookahead}")
        if self.episode_order not in EPISODE_ORDERS:
            raise ValueError(f"episode_order must be one of {EPISODE_ORDERS}, "
                             f"not {self.episode_order!r}")


def initial_weights() -> np.ndarray:
    return np.ones(N_FEATURES)


def features(levels, valves) -> np.ndarray:
    """phi(s, a) for states ``levels`` and actions ``valves`` (broadcast), shape (..., 7)."""
    levels, valves = np.broadcast_arrays(np.asarray(levels, float), np.asarray(valves, float))
    return np.concatenate([levels * (1.0 + valves) / 200.0, np.ones(levels.shape[:-1] + (1,))],
                          axis=-1)


def q_values(weights, levels) -> np.ndarray:
    """Q(s, a) for all 64 actions: ``sum_i w_i T_i (1 + a_i) / 200 + w_7``, shape (..., 64)."""
    scaled = np.asarray(levels, float) * weights[:model.N_TANKS] / 200.0
    return scaled.sum(axis=-1, keepdims=True) + scaled @ model.ACTIONS.T + weights[-1]


def greedy_action(weights, levels) -> int:
    """argmax_a Q(s, a); the lowest action number among equals."""
    return int(np.argmax(q_values(weights, levels)))


def exploration_policy(q) -> np.ndarray:
    """pi_exp(a | s) proportional to Q(s, a) - min_a' Q(s, a'), uniform when all are equal."""
    advantage = q - q.min(axis=-1, keepdims=True)
    total = advantage.sum(axis=-1, keepdims=True)
    return np.where(total > 0, advantage / np.where(total > 0, total, 1.0), 1.0 / N_ACTIONS)


def greedy_policy(q) -> np.ndarray:
    """All probability on argmax_a Q: with n = 1 the tree backup becomes TD(0)."""
    probabilities = np.zeros_like(q)
    np.put_along_axis(probabilities, np.argmax(q, axis=-1)[..., None], 1.0, axis=-1)
    return probabilities


Policy = Callable[[np.ndarray], np.ndarray]


def _sample(probabilities: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    cumulative = np.cumsum(probabilities, axis=-1)
    draws = rng.random(len(probabilities))[:, None] * cumulative[:, -1:]
    return np.minimum((cumulative <= draws).sum(axis=-1), N_ACTIONS - 1)


def _take_action(levels, valves, predict) -> np.ndarray:
    """Hold each episode's action for H(s) model steps, or until the goal test holds."""
    duration = model.hierarchy(levels)
    for held in range(int(duration.max())):
        moving = (held < duration) & ~model.is_terminal(levels)
        if not moving.any():
            break
        levels = levels.copy()
        levels[moving] = predict(levels[moving], valves[moving])
    return levels


def run_episodes(weights, starts, predict, config: TreeBackupConfig,
                 rng: np.random.Generator, policy: Policy = exploration_policy) -> np.ndarray:
    """Run one episode from each row of ``starts`` (levels), updating ``weights`` in place,
    in ``config.episode_order``. Returns the weights. ``predict(levels, valves)`` is the
    model; ``policy`` maps Q values (..., 64) to action probabilities (pi_exp unless a
    test says otherwise).
    """
    states = np.array(starts, dtype=float).reshape(-1, model.N_TANKS)
    if config.episode_order == "batched":
        return _run_batch(weights, states, predict, config, rng, policy)
    for start in states:
        _run_batch(weights, start[None], predict, config, rng, policy)
    return weights


def _run_batch(weights, states, predict, config: TreeBackupConfig,
               rng: np.random.Generator, policy: Policy) -> np.ndarray:
    """Episodes from the rows of ``states`` side by side (one row: Algorithm 2 as written)."""
    n_episodes, d, n, gamma = len(states), config.depth, config.lookahead, config.gamma
    rows = np.arange(n_episodes)
    # Per-episode records, indexed by step t: s_t, a_t, Q_t, delta_t and pi_t.
    s_hist = np.zeros((d + 1, n_episodes, model.N_TANKS))
    a_hist = np.zeros((d + 1, n_episodes), dtype=int)
    q_hist = np.zeros((d + 1, n_episodes))
    pi_hist = np.zeros((d + 1, n_episodes))
    delta = np.zeros((d, n_episodes))
    end = np.full(n_episodes, np.iinfo(np.int64).max)  # T, the step the goal was reached

    q = q_values(weights, states)
    a_hist[0] = _sample(policy(q), rng)
    q_hist[0] = q[rows, a_hist[0]]
    s_hist[0] = states
    for t in range(d):
        live = t < end  # episodes still taking actions
        if live.any():
            s_t, a_t = s_hist[t, live], a_hist[t, live]
            s_next = _take_action(s_t, model.ACTIONS[a_t], predict)
            r = model.reward(s_next)
            goal = model.is_terminal(s_next)
            q_next = q_values(weights, s_next)
            p_next = policy(q_next)
            expected = np.where(goal, 0.0, (p_next * q_next).sum(axis=-1))
            delta[t, live] = r + gamma * expected - q_hist[t, live]
            a_next = _sample(p_next, rng)
            idx = np.flatnonzero(live)
            s_hist[t + 1, idx] = s_next
            a_hist[t + 1, idx] = a_next
            q_hist[t + 1, idx] = q_next[np.arange(len(idx)), a_next]
            pi_hist[t + 1, idx] = p_next[np.arange(len(idx)), a_next]
            end[idx[goal]] = t + 1
        tau = t - n + 1
        if tau < 0:
            continue
        updating = np.flatnonzero(tau <= end - 1)  # the paper's loop runs while tau < T - 1
        if len(updating) == 0:
            break
        # G = Q_tau + sum_{k=tau}^{min(tau+n-1, T-1)} delta_k prod_{i=tau+1}^{k} gamma pi_i
        ks = np.arange(tau, tau + n)
        discount = np.cumprod(np.vstack([np.ones(n_episodes),
                                         gamma * pi_hist[tau + 1:tau + n]]), axis=0)
        counted = ks[:, None] <= end[None, :] - 1
        returns = q_hist[tau] + (np.where(counted, discount * delta[ks], 0.0)).sum(axis=0)
        phi = features(s_hist[tau], model.ACTIONS[a_hist[tau]])
        for j in updating:
            error = phi[j] @ weights - returns[j]
            weights -= config.alpha * error * phi[j]
    return weights
