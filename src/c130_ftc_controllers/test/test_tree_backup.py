"""Variable n-step tree backup (Algorithm 2) against updates computed by hand."""
import numpy as np
import pytest

from c130_fuel_sim import model
from c130_ftc_controllers.prediction import PredictionModel
from c130_ftc_controllers.tree_backup import (TreeBackupConfig, exploration_policy, features,
                                              greedy_action, greedy_policy, initial_weights,
                                              q_values, run_episodes)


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
    # TD(0): G = R + 0.75 * 6.8; w <- w - 0.1 (Q0 - G) phi, with phi(s0, all open) = 1.
    reward = 580 / 600 + 1.0
    target = reward + 0.75 * 6.8
    expected = 1.0 - 0.1 * (7.0 - target) * 1.0
    weights = run_episodes(initial_weights(), [np.full(6, 100.0)], PredictionModel(),
                           TreeBackupConfig(alpha=0.1, gamma=0.75, depth=1, lookahead=1),
                           np.random.default_rng(0), policy=greedy_policy)
    np.testing.assert_allclose(weights, np.full(7, expected))
    assert expected == pytest.approx(1.0066666667)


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


def test_greedy_action_opens_exactly_the_valves_with_positive_weights():
    rng = np.random.default_rng(7)
    for _ in range(200):
        weights = rng.normal(size=7)
        levels = rng.uniform(1, 100, 6)
        chosen = model.ACTIONS[greedy_action(weights, levels)]
        np.testing.assert_array_equal(chosen, weights[:6] > 0)


def test_exploration_policy_is_proportional_to_q_minus_its_minimum():
    q = np.array([1.0, 3.0, 2.0, 1.0])
    np.testing.assert_allclose(exploration_policy(q), [0, 2 / 3, 1 / 3, 0])
    np.testing.assert_allclose(exploration_policy(np.full(64, 5.0)), np.full(64, 1 / 64))


def test_batched_episodes_are_deterministic_and_learn_finite_weights():
    starts = np.random.default_rng(0).choice([20.0, 40, 60, 80, 100], size=(50, 6))

    def learn(seed):
        return run_episodes(initial_weights(), starts, PredictionModel(model.Leak(3)),
                            TreeBackupConfig(depth=30, lookahead=10), np.random.default_rng(seed))

    np.testing.assert_array_equal(learn(1), learn(1))
    assert not np.array_equal(learn(1), learn(2))
    assert np.isfinite(learn(1)).all()


def test_lookahead_longer_than_depth_is_refused():
    with pytest.raises(ValueError, match="lookahead"):
        TreeBackupConfig(depth=5, lookahead=6)
