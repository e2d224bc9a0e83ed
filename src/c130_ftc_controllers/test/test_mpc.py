"""MPC (Algorithm 1) on states whose answer can be checked by hand or by brute force."""
import math

import numpy as np
import pytest

from c130_fuel_sim import model
from c130_ftc_controllers.mpc import MpcConfig, MpcController, plan, sampled_actions
from c130_ftc_controllers.prediction import PredictionModel


def test_horizon_one_picks_the_argmin_of_d_over_all_64_actions():
    # Left-heavy: after pumping [70, 50, 50, 50, 50, 10], D = 3 * 60 = 180 with the valves
    # closed. Opening V1 V2 VLA V4 pulls the conduit to 45 and moves the moment by
    # (3(-25) + 2(-5) + (-5) - 3(35)) / 4 = -48.75: D = 131.25, the best there is.
    levels = np.array([80.0, 50, 50, 50, 50, 20])
    predict = PredictionModel()
    action = plan(levels, predict, MpcConfig(), np.random.default_rng(0))
    distances = model.imbalance(model.step(levels, model.ACTIONS))
    assert distances[0] == pytest.approx(180)
    assert action == int(np.argmin(distances))
    assert distances[action] == pytest.approx(131.25)
    np.testing.assert_array_equal(model.ACTIONS[action], [1, 1, 1, 0, 0, 1])
    assert predict.evaluations == 64


def test_ties_go_to_the_lowest_action_number():
    # Balanced tanks and no leak: every symmetric configuration keeps D = 0.
    assert plan(np.full(6, 100.0), PredictionModel(), MpcConfig(), np.random.default_rng(0)) == 0


@pytest.mark.parametrize("density, per_expansion", [(1.0, 64), (0.5, 32), (0.3, 20),
                                                    (0.2, 13), (0.01, 1)])
def test_density_advances_exactly_ceil_64_rho_actions_per_expansion(density, per_expansion):
    config = MpcConfig(horizon=1, density=density)
    assert config.actions_per_expansion == per_expansion == math.ceil(64 * density)
    predict = PredictionModel()
    plan(np.full(6, 100.0), predict, config, np.random.default_rng(1))
    assert predict.evaluations == per_expansion
    # Two levels from full tanks (none at the goal): each depth-1 child with levels not
    # seen before is expanded by k actions; the repeats (configurations that move no fuel
    # give the same levels) are not.
    predict = PredictionModel()
    plan(np.full(6, 100.0), predict, MpcConfig(horizon=2, density=density),
         np.random.default_rng(1))
    first = sampled_actions(1, config, np.random.default_rng(1))[0]
    distinct = len(np.unique(model.step(np.full(6, 100.0), model.ACTIONS[first]), axis=0))
    assert predict.evaluations == per_expansion + per_expansion * distinct


def test_low_density_chooses_among_the_sampled_actions_only():
    levels = np.array([80.0, 50, 50, 50, 50, 20])
    config = MpcConfig(density=0.2)
    subset = sampled_actions(1, config, np.random.default_rng(5))[0]
    assert len(set(subset)) == 13
    action = plan(levels, PredictionModel(), config, np.random.default_rng(5))
    distances = model.imbalance(model.step(levels, model.ACTIONS[subset]))
    assert action == subset[int(np.argmin(distances))]


def test_horizon_two_chooses_differently_and_ends_better_two_steps_on():
    levels = np.array([70.0, 100, 40, 90, 80, 20])
    leak = model.paper_scenario(2)
    effects = leak.effects()
    first = {h: plan(levels, PredictionModel(leak), MpcConfig(horizon=h),
                     np.random.default_rng(0)) for h in (1, 2)}
    assert first[1] != first[2]

    def after(action):
        one = model.step(levels, model.ACTIONS[action], effects)
        return model.imbalance(one), model.imbalance(model.step(one, model.ACTIONS, effects)).min()

    (one_1, two_1), (one_2, two_2) = after(first[1]), after(first[2])
    assert one_1 < one_2          # horizon 1 is greedier for the next step ...
    assert two_2 < two_1          # ... horizon 2 reaches the better state a step later
    assert two_2 == pytest.approx(0.0, abs=1e-9)


def test_same_seed_same_actions():
    def actions(seed):
        controller = MpcController(MpcConfig(density=0.3), seed=seed)
        controller.diagnose(model.paper_scenario(4))
        levels, chosen = model.initial_levels(), []
        while not model.is_terminal(levels):
            decision = controller.act(levels, len(chosen))
            chosen.append(decision.action)
            levels = model.step(levels, decision.valves, model.paper_scenario(4).effects())
        return chosen

    assert actions(3) == actions(3)
    assert actions(3) != actions(4)


def test_invalid_configurations_are_refused():
    with pytest.raises(ValueError, match="horizon"):
        MpcConfig(horizon=0)
    with pytest.raises(ValueError, match="density"):
        MpcConfig(density=0.0)


def brute_force(levels, leak, horizon):
    """Every action sequence, no state dropped: the first action on the path to the
    first lowest-D state in breadth-first order (a repeated state never wins: its D equals
    an earlier one's)."""
    effects, frontier, distances = leak.effects(), np.asarray(levels)[None], []
    for _ in range(horizon):
        frontier = model.step(frontier[:, None, :], model.ACTIONS[None], effects).reshape(-1, 6)
        distances.append(model.imbalance(frontier))
    best = int(np.argmin(np.concatenate(distances)))
    for depth, level in enumerate(distances):
        if best < len(level):
            return best // 64 ** depth
        best -= len(level)


@pytest.mark.parametrize("horizon", [2, 3])
def test_dropping_repeated_levels_changes_no_decision(horizon):
    rng = np.random.default_rng(horizon)
    for trial in range(6 if horizon == 2 else 2):
        levels, leak = rng.uniform(30, 100, 6), model.paper_scenario(int(rng.integers(7)))
        assert plan(levels, PredictionModel(leak), MpcConfig(horizon=horizon),
                    np.random.default_rng(0)) == brute_force(levels, leak, horizon), trial


def test_horizon_is_bounded_where_the_search_still_runs():
    from c130_ftc_controllers import registry
    from c130_ftc_controllers.mpc import MAX_HORIZON
    assert registry.param("mpc", "horizon").bounds == (1, MAX_HORIZON) == (1, 3)
    with pytest.raises(ValueError, match="horizon"):
        registry.param("mpc", "horizon").check(4)


@pytest.mark.parametrize("horizon", [2, 3])
def test_a_state_no_action_changes_gets_an_answer_at_every_horizon(horizon):
    # Every tank empty (an estimator's estimate of a trial's final state): each action
    # leads back to the same levels, which the search has seen; it answers all closed.
    assert plan(np.zeros(6), PredictionModel(), MpcConfig(horizon=horizon),
                np.random.default_rng(0)) == 0
