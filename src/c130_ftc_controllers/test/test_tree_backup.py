"""Variable n-step tree backup (Algorithm 2) against updates computed by hand."""
import functools

import numpy as np
import pytest

from c130_fuel_sim import model
from c130_ftc_controllers.prediction import UNLIMITED, PredictionModel
from c130_ftc_controllers.tree_backup import (
    LONGEST_ACTION,
    TreeBackupConfig,
    action_periods,
    exploration_policy,
    features,
    greedy_action,
    greedy_policy,
    initial_weights,
    q_values,
    run_episodes,
)


def test_features_and_q_values_by_hand():
    levels = np.array([100.0, 50, 0, 20, 40, 60])
    valves = np.array([1, 0, 1, 0, 0, 1])
    np.testing.assert_allclose(features(levels, valves), [1.0, 0.25, 0, 0.1, 0.2, 0.6, 1])
    weights = np.arange(1.0, 8.0)
    q = q_values(weights, levels)
    assert q.shape == (64,)
    assert q[model.action_index(valves)] == pytest.approx(features(levels, valves) @ weights)


def test_n1_greedy_update_equals_td0_by_hand():
    # From full tanks, w = 1: Q(s, a) = 4 + |a| / 2, so greedy opens all: Q0 = 7.
    # All open, no leak: s1 = [91.67, 99.17, 99.17, 99.17, 99.17, 91.67], total 580, D = 0.
    # R = 580/600 + 1/(1 + 0); max_a Q(s1, a) = 580/100 + 1 = 6.8.
    # TD(0): G = R + 0.75 * 6.8 = 59/30 + 5.1 = 7.0667; w <- w - 0.1 (Q0 - G) phi, with
    # phi(s0, all open) = 1 and Q0 - G = -1/15: every weight is 1 + 0.1 / 15 = 1.00667.
    weights = run_episodes(initial_weights(), [np.full(6, 100.0)], PredictionModel(),
                           TreeBackupConfig(alpha=0.1, gamma=0.75, depth=1, lookahead=1),
                           np.random.default_rng(0), policy=greedy_policy)
    np.testing.assert_allclose(weights, np.full(7, 1 + 0.1 / 15))


def test_a_terminal_state_inside_the_lookahead_cuts_the_return():
    # From 4 in every tank one all-open step burns 20 of the 24: the goal (<= 5) is reached
    # at T = 1 with s1 = [1/6, 1/6, 5/3, 5/3, 1/6, 1/6], D = 0. The return is R alone:
    # no bootstrap, and no delta beyond T - 1, whatever n.
    start = np.full(6, 4.0)
    q0 = 6 * 4 * 2 / 200 + 1                     # Q(s0, all open) = 1.24
    reward = 4 / 600 + 1.0
    phi = np.array([0.04] * 6 + [1.0])
    expected = initial_weights() - 0.1 * (q0 - reward) * phi
    predict = PredictionModel()
    weights = run_episodes(initial_weights(), [start], predict,
                           TreeBackupConfig(alpha=0.1, gamma=0.75, depth=4, lookahead=3),
                           np.random.default_rng(0), policy=greedy_policy)
    np.testing.assert_allclose(weights, expected)
    assert predict.evaluations == 1


@pytest.mark.parametrize("levels, duration", [
    ([100, 100, 100, 100, 100, 99], 1),   # D = 3: H = 1 + floor(log10 4) = 1
    ([100, 100, 100, 100, 100, 90], 2),   # D = 30: H = 2
    ([100, 100, 100, 100, 100, 60], 3),   # D = 120: H = 3
])
def test_the_hierarchy_sets_how_many_model_steps_an_action_lasts(levels, duration):
    predict = PredictionModel()
    run_episodes(initial_weights(), [levels], predict, TreeBackupConfig(depth=1, lookahead=1),
                 np.random.default_rng(0))
    assert predict.evaluations == duration


@pytest.mark.parametrize("hierarchy, period, periods", [
    (1, 1.0, 1), (3, 1.0, 3),             # the paper's period: H(s) steps
    (1, 0.25, 4), (2, 0.25, 8),           # shorter periods: H(s) / period of them
    (1, 0.4, 3), (3, 0.3000000000000001, 10),  # 2.5 rounds up; 9.999... is 10
    (3, 2.0, 2), (1, 2.0, 1), (1, 4.0, 1),     # 1.5 up to 2; 0.5 up to 1; at least one
])
def test_a_look_ahead_action_lasts_its_hierarchy_in_whole_control_periods(hierarchy, period,
                                                                           periods):
    assert action_periods(hierarchy, period) == periods


@pytest.mark.parametrize("dt, substeps, periods", [(0.25, 1, 12), (0.25, 4, 3), (1.0, 2, 2)])
def test_an_episode_holds_its_action_for_its_hierarchy_in_control_periods(dt, substeps,
                                                                          periods):
    # D = 120: H = 3 time units, so 3 / period periods of ``substeps`` substeps of dt, one
    # evaluation each; the TD(0) update (greedy, w = 1: all open) then learns from the
    # state those substeps reach, as in test_n1_greedy_update_equals_td0_by_hand.
    start = np.array([100.0, 100, 100, 100, 100, 60])
    predict = PredictionModel(dt=dt, substeps=substeps)
    weights = run_episodes(initial_weights(), [start], predict,
                           TreeBackupConfig(alpha=0.1, gamma=0.75, depth=1, lookahead=1),
                           np.random.default_rng(0), policy=greedy_policy)
    assert predict.evaluations == periods == action_periods(3, dt * substeps)
    after = start
    for _ in range(periods * substeps):
        after = model.step(after, model.ACTIONS[63], None, dt)
    target = model.reward(after) + 0.75 * q_values(initial_weights(), after).max()
    phi = features(start, model.ACTIONS[63])
    q0 = phi @ initial_weights()
    np.testing.assert_allclose(weights, initial_weights() - 0.1 * (q0 - target) * phi,
                               rtol=1e-12)


def test_the_longest_look_ahead_action_is_three_time_units():
    assert LONGEST_ACTION == 3 == int(model.hierarchy([100, 100, 100, 0, 0, 0]))


def test_a_budget_cuts_learning_as_depth_does_and_starts_no_later_episode():
    # Sequential episodes from three states: the budget the first two actions of the first
    # episode take (measured with depth 2) stops it there, as depth 2 does, and the other
    # two never start; a budget of everything they take changes nothing.
    starts = np.array([[100.0, 90, 80, 70, 60, 50], [50.0, 60, 70, 80, 90, 100],
                       [70.0, 70, 70, 70, 70, 20]])

    def learn(rows, budget=UNLIMITED, depth=5):
        predict = PredictionModel()
        weights = run_episodes(initial_weights(), rows, predict,
                               TreeBackupConfig(depth=depth, lookahead=2),
                               np.random.default_rng(3), budget=budget)
        return weights, predict.evaluations

    full, spent = learn(starts)
    two_actions, two_spent = learn(starts[:1], depth=2)
    assert two_spent < spent
    cut, cut_spent = learn(starts, budget=two_spent)
    np.testing.assert_array_equal(cut, two_actions)
    assert cut_spent == two_spent
    unlimited, unlimited_spent = learn(starts, budget=spent)
    np.testing.assert_array_equal(unlimited, full)
    assert unlimited_spent == spent


def test_a_budget_cuts_batched_episodes_at_the_step_that_does_not_fit():
    starts = np.array([[100.0, 90, 80, 70, 60, 50], [50.0, 60, 70, 80, 90, 100],
                       [70.0, 70, 70, 70, 70, 20]])

    def learn(budget=UNLIMITED, depth=5):
        predict = PredictionModel()
        weights = run_episodes(initial_weights(), starts, predict,
                               TreeBackupConfig(depth=depth, lookahead=2,
                                                episode_order="batched"),
                               np.random.default_rng(3), budget=budget)
        return weights, predict.evaluations

    two_steps, spent = learn(depth=2)
    for budget in (spent, spent + 2):  # the third step of all three takes more than 2
        weights, cut_spent = learn(budget)
        np.testing.assert_array_equal(weights, two_steps)
        assert cut_spent == spent


def test_greedy_action_opens_the_valves_with_positive_weights():
    rng = np.random.default_rng(7)
    for _ in range(200):
        weights = rng.normal(size=7)
        levels = rng.uniform(1, 100, 6)
        chosen = model.ACTIONS[greedy_action(weights, levels)]
        np.testing.assert_array_equal(chosen, weights[:6] > 0)


ALL_BUT_V1 = int(model.action_index([0, 1, 1, 1, 1, 1]))


@pytest.mark.parametrize("gain, chosen", [(0.0, ALL_BUT_V1), (1e-9, ALL_BUT_V1), (1e-8, 63)])
def test_greedy_action_keeps_a_valve_closed_that_gains_no_more_than_the_tolerance(gain, chosen):
    # Full tanks, w = 1 but w1: Q(all open) is about 7, so Q values within 7e-9 are equal.
    # Opening V1 adds w1 T1 / 200 = gain; closed is the lower action number (V1 is the
    # most significant bit), so it wins every tie, the exact one included.
    weights = np.array([2 * gain, 1, 1, 1, 1, 1, 1])
    levels = np.full(6, 100.0)
    q = q_values(weights, levels)
    assert q[63] - q[ALL_BUT_V1] == pytest.approx(gain, abs=1e-15)
    assert greedy_action(weights, levels) == chosen


def test_the_compiled_greedy_policy_decides_ties_by_the_rule():
    np.testing.assert_array_equal(greedy_policy(np.array([1.0, 2.0 - 1e-10, 2.0, 0.0])),
                                  [0, 1, 0, 0])
    np.testing.assert_array_equal(greedy_policy(np.array([1.0, 2.0 - 1e-8, 2.0, 0.0])),
                                  [0, 0, 1, 0])


def test_exploration_policy_is_proportional_to_q_minus_its_minimum():
    q = np.array([1.0, 3.0, 2.0, 1.0])
    np.testing.assert_allclose(exploration_policy(q), [0, 2 / 3, 1 / 3, 0])
    np.testing.assert_allclose(exploration_policy(np.full(64, 5.0)), np.full(64, 1 / 64))


def test_batched_episodes_are_deterministic_and_learn_finite_weights():
    starts = np.random.default_rng(0).choice([20.0, 40, 60, 80, 100], size=(50, 6))

    def learn(seed):
        return run_episodes(initial_weights(), starts, PredictionModel(model.paper_scenario(3)),
                            TreeBackupConfig(depth=30, lookahead=10), np.random.default_rng(seed))

    np.testing.assert_array_equal(learn(1), learn(1))
    assert not np.array_equal(learn(1), learn(2))
    assert np.isfinite(learn(1)).all()


def test_lookahead_longer_than_depth_is_refused():
    with pytest.raises(ValueError, match="lookahead"):
        TreeBackupConfig(depth=5, lookahead=6)


# --- n >= 2 by hand: a three-step episode -----------------------------------------------
# From 8 in every tank with every valve open, the tanks stay balanced (D = 0, so H = 1 and
# each action lasts one model step) and the goal is reached after three actions:
#   s0 = 8 each (48)  ->  s1 = [7/6, 17/3, 43/6, 43/6, 17/3, 7/6] (28)
#   ->  s2 = [1/3, 1/3, 10/3, 10/3, 1/3, 1/3] (8)  ->  s3 = 0 (the goal, T = 3).
# The policy puts 3/4 on "all open" (63) and 1/4 on "all but V4" (62), so the tree
# backup's expectations and its pi_{k+1} factors are not trivial. With seed 5 every draw
# picks 63 (checked below), so the episode is the one written above.
S = [np.full(6, 8.0), np.array([7 / 6, 17 / 3, 43 / 6, 43 / 6, 17 / 3, 7 / 6]),
     np.array([1, 1, 10, 10, 1, 1]) / 3, np.zeros(6)]
REWARDS = [28 / 600 + 1, 8 / 600 + 1, 0 / 600 + 1]      # R(s_{t+1}) = total / 600 + 1 / (1 + 0)
ALL, ALL_BUT_V4, PI = 63, 62, 0.75
ALPHA, GAMMA, SEED = 0.1, 0.75, 5


THREE_QUARTERS_ALL_OPEN = np.zeros(64)
THREE_QUARTERS_ALL_OPEN[ALL], THREE_QUARTERS_ALL_OPEN[ALL_BUT_V4] = PI, 1 - PI


def q(w, s, a):
    return features(s, model.ACTIONS[a]) @ w


def expected_q(w, s):
    return PI * q(w, s, ALL) + (1 - PI) * q(w, s, ALL_BUT_V4)


def hand_deltas(w):
    """delta_t = R_t + gamma sum_a pi(a|s_{t+1}) Q(s_{t+1}, a) - Q_t; at the goal R_t - Q_t."""
    return [REWARDS[0] + GAMMA * expected_q(w, S[1]) - q(w, S[0], ALL),
            REWARDS[1] + GAMMA * expected_q(w, S[2]) - q(w, S[1], ALL),
            REWARDS[2] - q(w, S[2], ALL)]


def gradient_step(w, s, target):
    phi = features(s, model.ACTIONS[ALL])
    return w - ALPHA * (phi @ w - target) * phi


def learn_three_steps(n, depth):
    predict = PredictionModel()
    weights = run_episodes(initial_weights(), [S[0]], predict,
                           TreeBackupConfig(ALPHA, GAMMA, depth, n), np.random.default_rng(SEED),
                           policy=THREE_QUARTERS_ALL_OPEN)
    return weights, predict


def test_the_toy_episode_is_the_one_written_down():
    assert (np.random.default_rng(SEED).random(4) >= 1 - PI).all()  # every draw picks 63
    for before, after in zip(S, S[1:]):
        np.testing.assert_allclose(model.step(before, model.ACTIONS[ALL]), after, atol=1e-12)
    _, predict = learn_three_steps(n=2, depth=4)
    assert predict.evaluations == 3


def test_two_step_tree_backup_return_by_hand():
    # Every Q_t and delta_t is taken before the first update (at t = 1), so all use w0.
    w0 = initial_weights()
    d0, d1, d2 = hand_deltas(w0)
    q0, q1, q2 = q(w0, S[0], ALL), q(w0, S[1], ALL), q(w0, S[2], ALL)
    w1 = gradient_step(w0, S[0], q0 + d0 + GAMMA * PI * d1)      # tau = 0, at t = 1
    w2 = gradient_step(w1, S[1], q1 + d1 + GAMMA * PI * d2)      # tau = 1, at t = 2
    w3 = gradient_step(w2, S[2], q2 + d2)                        # tau = 2 = T - 1, at t = 3
    weights, _ = learn_three_steps(n=2, depth=4)
    np.testing.assert_allclose(weights, w3, rtol=1e-12)


def test_three_step_tree_backup_return_by_hand():
    w0 = initial_weights()
    d0, d1, d2 = hand_deltas(w0)
    q0, q1, q2 = q(w0, S[0], ALL), q(w0, S[1], ALL), q(w0, S[2], ALL)
    w1 = gradient_step(w0, S[0], q0 + d0 + GAMMA * PI * d1 + (GAMMA * PI) ** 2 * d2)
    w2 = gradient_step(w1, S[1], q1 + d1 + GAMMA * PI * d2)      # cut at T - 1 = 2
    w3 = gradient_step(w2, S[2], q2 + d2)
    weights, _ = learn_three_steps(n=3, depth=5)
    np.testing.assert_allclose(weights, w3, rtol=1e-12)


def test_an_episode_stops_updating_at_depth_d():
    # n = 3 with d = 4: the loop ends at t = 4 before tau = 2 is updated (while t < d).
    w0 = initial_weights()
    d0, d1, d2 = hand_deltas(w0)
    q0, q1 = q(w0, S[0], ALL), q(w0, S[1], ALL)
    w1 = gradient_step(w0, S[0], q0 + d0 + GAMMA * PI * d1 + (GAMMA * PI) ** 2 * d2)
    w2 = gradient_step(w1, S[1], q1 + d1 + GAMMA * PI * d2)
    weights, _ = learn_three_steps(n=3, depth=4)
    np.testing.assert_allclose(weights, w2, rtol=1e-12)


# --- episodes one after another (Algorithm 3) -------------------------------------------
def test_sequential_episodes_each_start_from_the_weights_the_last_one_left():
    starts = np.random.default_rng(0).choice([20.0, 40, 60, 80, 100], size=(6, 6))
    config = TreeBackupConfig(depth=30, lookahead=10)
    together = run_episodes(initial_weights(), starts, PredictionModel(model.paper_scenario(3)), config,
                            np.random.default_rng(4))
    one_by_one, rng = initial_weights(), np.random.default_rng(4)
    for start in starts:
        one_by_one = run_episodes(one_by_one, [start], PredictionModel(model.paper_scenario(3)), config,
                                  rng)
    np.testing.assert_array_equal(together, one_by_one)
    batched = run_episodes(initial_weights(), starts, PredictionModel(model.paper_scenario(3)),
                           TreeBackupConfig(depth=30, lookahead=10, episode_order="batched"),
                           np.random.default_rng(4))
    assert not np.allclose(batched, together)


def test_a_policy_is_pi_exp_greedy_or_64_fixed_probabilities():
    run = functools.partial(run_episodes, initial_weights(), [np.full(6, 100.0)],
                            PredictionModel(), TreeBackupConfig(), np.random.default_rng(0))
    with pytest.raises(ValueError, match="policy must be"):
        run(policy=lambda q: q)
    for bad in (np.full(63, 1 / 63), np.full(64, 1.0), -THREE_QUARTERS_ALL_OPEN):
        with pytest.raises(ValueError, match="64 non-negative action probabilities"):
            run(policy=bad)
    uniform = run(policy=np.full(64, 1 / 64))
    assert np.isfinite(uniform).all() and not np.array_equal(uniform, initial_weights())
