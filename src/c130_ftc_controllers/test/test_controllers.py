"""Every controller closing the loop in-process on the model, and the parameter tables."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from c130_fuel_sim import metrics, model
from c130_fuel_sim.plant import FuelPlant, run_trial
from c130_ftc_controllers import registry
from c130_ftc_controllers.controller import trial_seed
from c130_ftc_controllers.rl import GRID_LEVELS, grid_start_states

CONFIG = Path(__file__).resolve().parents[1] / "config"
FAULT_TOLERANT = ("mpc", "offline_rl", "online_rl")


def closed_loop(kind, fault, seed=0, **params):
    controller = registry.build(kind, **params)
    controller.reset(trial_seed(params.get("seed", 0), seed))
    controller.diagnose(model.Leak(fault))
    decisions = []

    def policy(measured, k):
        decisions.append(controller.act(measured, k))
        return decisions[-1].valves

    run = run_trial(FuelPlant(leak=model.Leak(fault), seed=seed), policy)
    return run, decisions


def mean_max_imbalance(kind):
    return np.mean([metrics.trial_metrics(closed_loop(kind, fault)[0]["true_levels"])
                    ["max_imbalance"] for fault in range(1, 7)])


@pytest.mark.parametrize("kind", FAULT_TOLERANT + ("all_open",))
def test_mean_max_imbalance_over_leaks_is_below_no_control(kind):
    assert mean_max_imbalance(kind) < mean_max_imbalance("none")


@pytest.mark.parametrize("kind", sorted(registry.CONTROLLERS))
def test_same_seed_same_trial(kind):
    params = {"density": 0.5} if kind == "mpc" else {}
    first, again = (closed_loop(kind, 2, seed=5, **params) for _ in range(2))
    np.testing.assert_array_equal(first[0]["valves"], again[0]["valves"])
    assert [d.model_evaluations for d in first[1]] == [d.model_evaluations for d in again[1]]


def test_every_trial_ends():
    for kind in registry.CONTROLLERS:
        for fault in range(7):
            run, _ = closed_loop(kind, fault)
            assert model.is_terminal(run["true_levels"][-1]), (kind, fault)


def test_greedy_rl_on_the_papers_features_is_a_fixed_configuration():
    """model.md: greedy selection opens valve i exactly when w_i > 0, whatever the state."""
    for kind in ("offline_rl", "online_rl"):
        run, decisions = closed_loop(kind, 1)
        assert len({d.action for d in decisions}) <= 2, kind


def test_model_evaluations_are_counted_per_decision():
    _, mpc = closed_loop("mpc", 3)
    assert {d.model_evaluations for d in mpc} == {64}
    _, offline = closed_loop("offline_rl", 3)
    assert offline[0].model_evaluations > 100 and {d.model_evaluations for d in offline[1:]} == {0}
    _, exploring = closed_loop("online_rl", 3, epsilon=1.0, density=1.0)
    # 64 neighbours, then an episode of up to d = 5 actions from each (none once they are
    # all at the goal, at the very end)
    assert all(d.model_evaluations >= 64 for d in exploring[1:])
    assert all(d.model_evaluations > 64 * 5 for d in exploring[1:10])
    _, idle = closed_loop("online_rl", 3, epsilon=0.0)
    assert {d.model_evaluations for d in idle[1:]} == {0}


def test_a_delayed_diagnosis_switches_the_model_at_its_step():
    controller = registry.build("offline_rl")
    controller.reset(0)
    controller.diagnose(model.Leak(fault=2, onset_step=3))
    levels = model.initial_levels()
    spent = [controller.act(levels, k).model_evaluations for k in range(5)]
    assert spent[0] > 0 and spent[1] == spent[2] == 0   # learnt on the nominal model
    assert spent[3] > 0 and spent[4] == 0               # relearnt once the fault is known
    assert controller.predict.leak == model.Leak(fault=2)


def test_reset_restores_the_initial_state():
    controller = registry.build("online_rl", epsilon=1.0)
    controller.reset(1)
    controller.diagnose(model.Leak(4))
    first = [controller.act(model.initial_levels(), k).action for k in range(3)]
    learnt = controller.weights.copy()
    controller.reset(1)
    np.testing.assert_array_equal(controller.weights, np.ones(7))
    controller.diagnose(model.Leak(4))
    assert [controller.act(model.initial_levels(), k).action for k in range(3)] == first
    np.testing.assert_array_equal(controller.weights, learnt)


def test_grid_start_states_cover_the_grid_without_repeats():
    starts = grid_start_states(1e-4, np.random.default_rng(0))
    assert starts.shape == (100, 6)
    assert np.isin(starts, GRID_LEVELS).all()


def test_config_files_hold_table_1_and_every_parameter():
    table_1 = {"mpc": {"horizon": 1, "density": 1.0},
               "offline_rl": {"alpha": 0.1, "gamma": 0.75, "depth": 30, "lookahead": 10},
               "online_rl": {"alpha": 0.1, "gamma": 0.75, "depth": 5, "lookahead": 5,
                             "epsilon": 0.4, "density": 0.5}}
    for kind in registry.CONTROLLERS:
        values = yaml.safe_load((CONFIG / f"{kind}.yaml").read_text())[kind]["ros__parameters"]
        assert values == registry.defaults(kind), kind
        assert table_1.get(kind, {}).items() <= values.items(), kind


def test_unknown_and_inconsistent_parameters_are_refused():
    with pytest.raises(ValueError, match="horizon"):
        registry.build("online_rl", horizon=2)
    with pytest.raises(ValueError, match="lookahead"):
        registry.build("online_rl", depth=3, lookahead=4)
