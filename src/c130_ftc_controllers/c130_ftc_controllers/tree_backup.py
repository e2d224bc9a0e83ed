"""Variable n-step tree backup, the paper's Algorithm 2, on the paper's linear value
function ``Q(s, a) = w . phi(s, a)``, ``phi = [T1 (1 + V1) / 200, ..., T4 (1 + V4) / 200, 1]``.

Episodes run one after another by default, as Algorithm 3 calls them: each starts from
the weights the one before it left. ``episode_order = "batched"`` runs them side by side
instead (time-major): at each step t every live episode advances, then the updates of the
episodes whose tau = t - n + 1 has come are applied to the shared weights one after
another, in episode order. One model call then advances all of them, but an episode no
longer learns from the ones before it, so it learns something else (docs/paper.md:
what that does to the paper's numbers).

Two readings of the pseudo-code, made explicit:
- the return starts from the stored Q(s_tau, a_tau) (the paper's "G <- Q_t" is that value
  when n = 1, and the n-step return formula above the algorithm says so);
- an action lasts H(s_t) model steps, or fewer if the goal test holds on the way.

In time (model.md, "Time"): H(s) is a duration, so an action lasts H(s_t) rounded to whole
control periods, at least one (``action_periods``; at the paper's period, H(s_t) periods:
the steps above), each period the plant's substeps with the end test after every one, and
one model evaluation a period. The discount stays gamma per action, as Algorithm 2 has it:
model.md's ``gamma ** tau`` for a reward earned after time tau would discount an action
of H = 2 or 3 time units by gamma^2 or gamma^3 at the paper's period, which is not what the
paper's tree backup (nor this one before time) did.

An evaluation budget stops the learning where the next action (an episode's, or in
``batched`` order the next step's of every live episode, each counted at its full length)
would take it over: the episode cut there ends as one at depth d does, and no later
episode starts.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import guvectorize, njit

from c130_fuel_sim import model, ties

from .prediction import UNLIMITED, PredictionModel

N_FEATURES = model.N_TANKS + 1
N_ACTIONS = len(model.ACTIONS)
EPISODE_ORDERS = ("sequential", "batched")
_NEVER = np.iinfo(np.int64).max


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

    def __post_init__(self) -> None:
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


def action_periods(hierarchy: float, period: float) -> int:
    """The control periods a look-ahead action of duration H(s) = ``hierarchy`` (time)
    lasts at ``period``: the nearest whole number (halves up), at least one."""
    return max(1, math.floor(hierarchy / period + 0.5 + 1e-9))


_action_periods = njit(cache=True)(action_periods)

#: The longest look-ahead action in time: H(s) of the most imbalanced state full and empty
#: tanks can make (D = 600, H = 3).
LONGEST_ACTION = int(model.hierarchy(np.r_[np.full(3, model.FULL_LEVEL), np.zeros(3)]))


# Like the model's, the per-state pieces are compiled kernels (numba) with broadcasting
# faces, and the episodes run whole in compiled code: the tree backup makes thousands of
# tiny steps per decision, and numpy's per-call overhead on 6-vectors was most of online
# RL's time. Sums run in a fixed order (action by action, tank by tank).

@njit(cache=True)
def state_features(levels: np.ndarray, valves: np.ndarray, out: np.ndarray) -> None:
    for i in range(model.N_TANKS):
        out[i] = levels[i] * (1.0 + valves[i]) / 200.0
    out[model.N_TANKS] = 1.0


@njit(cache=True)
def state_q_values(weights: np.ndarray, levels: np.ndarray, actions: np.ndarray,
                   out: np.ndarray) -> None:
    scaled = np.empty(model.N_TANKS)
    base = 0.0
    for i in range(model.N_TANKS):
        scaled[i] = levels[i] * weights[i] / 200.0
        base += scaled[i]
    for a in range(actions.shape[0]):
        opened = 0.0
        for i in range(model.N_TANKS):
            opened += scaled[i] * actions[a, i]
        out[a] = base + opened + weights[model.N_TANKS]


@njit(cache=True)
def state_exploration_policy(q: np.ndarray, out: np.ndarray) -> None:
    lowest = q.min()
    total = 0.0
    for a in range(len(q)):
        out[a] = q[a] - lowest
        total += out[a]
    for a in range(len(q)):
        out[a] = out[a] / total if total > 0 else 1.0 / len(q)


@njit(cache=True)
def state_greedy_policy(q: np.ndarray, out: np.ndarray) -> None:
    out[:] = 0.0
    out[ties.state_lowest(-q)] = 1.0


@njit(cache=True)
def _features_of_rows(levels: np.ndarray, valves: np.ndarray, out: np.ndarray) -> None:
    for row in range(levels.shape[0]):
        state_features(levels[row], valves[row], out[row])


@guvectorize(["void(float64[:], float64[:], float64[:, :], float64[:])"], "(w),(n),(m,n)->(m)",
             cache=True)
def _q_values(weights: np.ndarray, levels: np.ndarray, actions: np.ndarray,
              out: np.ndarray) -> None:
    state_q_values(weights, levels, actions, out)


@guvectorize(["void(float64[:], float64[:])"], "(m)->(m)", cache=True)
def exploration_policy(q: np.ndarray, out: np.ndarray) -> None:
    """pi_exp(a | s) proportional to Q(s, a) - min_a' Q(s, a'), uniform when all are equal."""
    state_exploration_policy(q, out)


@guvectorize(["void(float64[:], float64[:])"], "(m)->(m)", cache=True)
def greedy_policy(q: np.ndarray, out: np.ndarray) -> None:
    """All probability on argmax_a Q (by the tie rule, as ``greedy_action``): with n = 1 the
    tree backup becomes TD(0)."""
    state_greedy_policy(q, out)


def features(levels: npt.ArrayLike, valves: npt.ArrayLike) -> np.ndarray:
    """phi(s, a) for states ``levels`` and actions ``valves`` (broadcast), shape (..., 7)."""
    levels, valves = np.broadcast_arrays(np.asarray(levels, float), np.asarray(valves, float))
    rows = (-1, model.N_TANKS)
    out = np.empty((levels.size // model.N_TANKS, N_FEATURES))
    _features_of_rows(levels.reshape(rows), valves.reshape(rows), out)
    return out.reshape(levels.shape[:-1] + (N_FEATURES,))


def q_values(weights: npt.ArrayLike, levels: npt.ArrayLike) -> np.ndarray:
    """Q(s, a) for all 64 actions: ``sum_i w_i T_i (1 + a_i) / 200 + w_7``, shape (..., 64)."""
    return _q_values(np.asarray(weights, float), np.asarray(levels, float), model.ACTIONS)


def greedy_action(weights: npt.ArrayLike, levels: npt.ArrayLike) -> int:
    """argmax_a Q(s, a), by the tie rule: Q values within 1e-9 are equal, and the lowest
    action number among equals wins (a valve whose tank holds too little to change Q
    beyond that stays closed)."""
    return ties.lowest(-q_values(weights, levels))


def greedy_actions(weights: npt.ArrayLike, levels: npt.ArrayLike) -> np.ndarray:
    """``greedy_action`` of each of a batch of states (B, 6)."""
    return ties.lowest_each(-q_values(weights, levels))


#: The Q-dependent policies ``run_episodes`` can follow, by the code its compiled episodes take.
_POLICY_CODES = {exploration_policy: 0, greedy_policy: 1}
_FIXED_POLICY = 2


def run_episodes(weights: np.ndarray, starts: npt.ArrayLike, predict: PredictionModel,
                 config: TreeBackupConfig, rng: np.random.Generator,
                 policy: Callable[..., np.ndarray] | npt.ArrayLike = exploration_policy,
                 budget: int = UNLIMITED) -> np.ndarray:
    """Run one episode from each row of ``starts`` (levels), updating ``weights`` (a float
    array) in place, in ``config.episode_order``, as far as ``budget`` (model evaluations)
    goes. Returns the weights. ``predict`` is the model (its fault, substeps, control
    period and process noise, drawn from its generator; its evaluations are counted).
    ``policy``, for both acting and the backup's expectations: pi_exp
    (``exploration_policy``), ``greedy_policy``, or 64 action probabilities that do not
    depend on the state (a fixed behaviour policy).
    """
    if weights.dtype != np.float64 or not weights.flags.c_contiguous:
        raise ValueError("weights must be a contiguous float64 array (it is updated in place)")
    if callable(policy):
        if policy not in _POLICY_CODES:
            raise ValueError("policy must be exploration_policy, greedy_policy or 64 action "
                             f"probabilities, not {policy!r}")
        code, fixed = _POLICY_CODES[policy], np.zeros(N_ACTIONS)
    else:
        code, fixed = _FIXED_POLICY, np.asarray(policy, dtype=float)
        if fixed.shape != (N_ACTIONS,) or (fixed < 0).any() or not np.isclose(fixed.sum(), 1):
            raise ValueError("a fixed policy is 64 non-negative action probabilities summing to 1")
    states = np.array(starts, dtype=float).reshape(-1, model.N_TANKS)
    predict.evaluations += _run_episodes(
        weights, states, config.episode_order == "batched", int(budget), predict.effects,
        predict.dt, predict.substeps, predict.period, predict.noisy, predict.noise.sigma,
        predict.rng, rng, config.alpha, config.gamma, config.depth, config.lookahead, code,
        fixed, model.ACTIONS)
    return weights


@njit(cache=True)
def _run_episodes(weights: np.ndarray, states: np.ndarray, batched: bool, budget: int,
                  *episode: Any) -> int:
    if batched:
        return _run_batch(weights, states, budget, *episode)[0]
    evaluations = 0
    for e in range(states.shape[0]):
        spent, exhausted = _run_batch(weights, states[e:e + 1], budget - evaluations, *episode)
        evaluations += spent
        if exhausted:
            break
    return evaluations


@njit(cache=True)
def _sample(probabilities: np.ndarray, rng: np.random.Generator) -> int:
    """An action drawn from ``probabilities`` with one uniform draw."""
    cumulative = np.cumsum(probabilities)
    draw = rng.random() * cumulative[-1]
    return min(int((cumulative <= draw).sum()), len(probabilities) - 1)


@njit(cache=True)
def _run_batch(weights: np.ndarray, states: np.ndarray, budget: int, effects: np.ndarray, dt: float,
               substeps: int, period: float, noisy: bool, sigma: float,
               noise_rng: np.random.Generator, rng: np.random.Generator, alpha: float,
               gamma: float, d: int, n: int, policy: int, fixed: np.ndarray,
               actions: np.ndarray) -> tuple[int, bool]:
    """Episodes from the rows of ``states`` side by side (one row: Algorithm 2 as written);
    returns the model evaluations and whether ``budget`` stopped them. Random draws come
    in the order a batched numpy implementation makes them: at each step, the process
    noise of every moving episode (period by period, episode by episode), then one action
    draw per live episode."""
    n_episodes, n_tanks, n_actions = states.shape[0], model.N_TANKS, actions.shape[0]
    # Per-episode records, indexed by step t: s_t, a_t, Q_t, delta_t and pi_t.
    s_hist = np.zeros((d + 1, n_episodes, n_tanks))
    a_hist = np.zeros((d + 1, n_episodes), dtype=np.int64)
    q_hist = np.zeros((d + 1, n_episodes))
    pi_hist = np.zeros((d + 1, n_episodes))
    delta = np.zeros((d, n_episodes))
    end = np.full(n_episodes, _NEVER)  # T, the step the goal was reached
    q, p = np.empty(n_actions), np.empty(n_actions)
    levels, duration = np.empty((n_episodes, n_tanks)), np.empty(n_episodes, dtype=np.int64)
    nxt, phi = np.empty(n_tanks), np.empty(n_tanks + 1)
    pumps = effects[model.PUMP]
    evaluations = 0

    def policy_of(q: np.ndarray, out: np.ndarray) -> None:
        if policy == 0:
            state_exploration_policy(q, out)
        elif policy == 1:
            state_greedy_policy(q, out)
        else:
            out[:] = fixed

    for e in range(n_episodes):
        state_q_values(weights, states[e], actions, q)
        policy_of(q, p)
        a_hist[0, e] = _sample(p, rng)
        q_hist[0, e] = q[a_hist[0, e]]
        s_hist[0, e] = states[e]
    for t in range(d):
        # Each live episode holds its action for H(s_t) in control periods, or until the
        # goal; the step is taken only if every such action fits in the budget.
        longest, needed = 0, 0
        for e in range(n_episodes):
            if t < end[e]:
                levels[e] = s_hist[t, e]
                duration[e] = _action_periods(model.state_hierarchy(levels[e]), period)
                longest = max(longest, duration[e])
                needed += duration[e]
        if evaluations + needed > budget:
            return evaluations, True
        for held in range(longest):
            for e in range(n_episodes):
                if t < end[e] and held < duration[e] and not model.state_is_terminal(
                        levels[e], pumps):
                    model.state_period(levels[e], actions[a_hist[t, e]], effects, dt,
                                       substeps, nxt)
                    evaluations += 1
                    for i in range(n_tanks):
                        levels[e, i] = (max(nxt[i] * noise_rng.normal(1.0, sigma), 0.0)
                                        if noisy else nxt[i])
        for e in range(n_episodes):
            if t >= end[e]:
                continue
            goal = model.state_is_terminal(levels[e], pumps)
            state_q_values(weights, levels[e], actions, q)
            policy_of(q, p)
            expected = 0.0
            if not goal:
                for a in range(n_actions):
                    expected += p[a] * q[a]
            delta[t, e] = model.state_reward(levels[e]) + gamma * expected - q_hist[t, e]
            a_next = _sample(p, rng)
            s_hist[t + 1, e] = levels[e]
            a_hist[t + 1, e] = a_next
            q_hist[t + 1, e] = q[a_next]
            pi_hist[t + 1, e] = p[a_next]
            if goal:
                end[e] = t + 1
        tau = t - n + 1
        if tau < 0:
            continue
        updated = False
        for e in range(n_episodes):
            if tau > end[e] - 1:  # the paper's loop runs while tau < T - 1
                continue
            updated = True
            # G = Q_tau + sum_{k=tau}^{min(tau+n-1, T-1)} delta_k prod_{i=tau+1}^{k} gamma pi_i
            discount, backed_up = 1.0, 0.0
            for k in range(tau, tau + n):
                if k > tau:
                    discount *= gamma * pi_hist[k, e]
                if k <= end[e] - 1:
                    backed_up += discount * delta[k, e]
            state_features(s_hist[tau, e], actions[a_hist[tau, e]], phi)
            estimate = 0.0
            for i in range(n_tanks + 1):
                estimate += phi[i] * weights[i]
            error = estimate - (q_hist[tau, e] + backed_up)
            for i in range(n_tanks + 1):
                weights[i] -= alpha * error * phi[i]
        if not updated:
            break
    return evaluations, False
