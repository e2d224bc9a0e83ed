"""Every controller closing the loop in-process on the model, and the parameter tables."""
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import yaml

from c130_fuel_sim import metrics, model
from c130_fuel_sim.gym_env import ENV_ID
from c130_fuel_sim.parameters import Param, ParameterError
from c130_fuel_sim.plant import NoiseSpec
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import run_in_env, simulate
from c130_ftc_controllers.controller import AllOpen
from c130_ftc_controllers.rl import GRID_LEVELS, GRID_SIZE, grid_start_indices, grid_start_states

CONFIG = Path(__file__).resolve().parents[1] / "config"
FAULT_TOLERANT = ("mpc", "offline_rl", "online_rl")


def closed_loop(kind, fault, seed=0, **params):
    return simulate(registry.build(kind, **params), model.paper_scenario(fault), plant_seed=seed,
                    controller_seed=params.get("seed", 0))


def mean_max_imbalance(kind):
    return np.mean([metrics.trial_metrics(closed_loop(kind, fault).true_levels)
                    ["max_imbalance"] for fault in range(1, 7)])


@pytest.mark.parametrize("kind", FAULT_TOLERANT + ("all_open",))
def test_mean_max_imbalance_over_leaks_is_below_no_control(kind):
    assert mean_max_imbalance(kind) < mean_max_imbalance("none")


@pytest.mark.parametrize("kind", sorted(registry.BUILT_IN))
def test_same_seed_same_trial(kind):
    params = {"density": 0.5} if kind == "mpc" else {}
    first, again = (closed_loop(kind, 2, seed=5, **params) for _ in range(2))
    np.testing.assert_array_equal(first.valves, again.valves)
    assert [d.model_evaluations for d in first.decisions] == \
        [d.model_evaluations for d in again.decisions]


def test_every_trial_applies_each_decision_through_the_model_up_to_its_first_end():
    """Engine demand ends any trial within about 30 steps whatever the valves do; what the
    harness must get right is that each step applies the valves its decision chose, through
    the model, and that it stops at the first terminal state, not before or after."""
    for kind in registry.BUILT_IN:
        for fault in range(7):
            run, scenario = closed_loop(kind, fault), model.paper_scenario(fault)
            steps = len(run.true_levels) - 1
            assert len(run.decisions) == len(run.valves) == steps > 0, (kind, fault)
            np.testing.assert_array_equal(
                run.valves, model.ACTIONS[[d.action for d in run.decisions]])
            for k in range(steps):
                np.testing.assert_array_equal(run.true_levels[k + 1], model.step(
                    run.true_levels[k], run.valves[k], scenario.effects(k)))
            ended = [bool(model.is_terminal(levels)) for levels in run.true_levels]
            assert ended == [False] * steps + [True], (kind, fault)


def test_online_rl_opens_every_valve_at_every_step_of_leak_trials_without_noise():
    """docs/paper.md's claim for online RL (every one of its decisions in paper.yaml was
    111111), checked on leak trials of its own here."""
    for fault in range(1, 7):
        for seed in range(3):
            actions = {d.action for d in simulate(registry.build("online_rl"), model.paper_scenario(fault),
                                                  plant_seed=seed).decisions}
            assert actions == {63}, (fault, seed, actions)


def test_offline_rl_runs_one_configuration_per_trial_the_valves_of_positive_weights():
    """model.md: greedy selection opens valve i exactly when w_i > 0, whatever the state.
    Offline RL learns once per diagnosis and never after, so every decision of a trial is
    the same configuration: docs/paper.md's "a fixed valve setting", checked as stated."""
    for fault in range(7):
        for seed in range(4):
            controller = registry.build("offline_rl")
            actions = {d.action for d in simulate(controller, model.paper_scenario(fault),
                                                  plant_seed=seed).decisions}
            expected = model.action_index(controller.weights[:6] > 0)
            assert actions == {expected}, (fault, seed, actions)


def test_model_evaluations_are_counted_per_decision():
    mpc = closed_loop("mpc", 3).decisions
    assert {d.model_evaluations for d in mpc} == {64}
    offline = closed_loop("offline_rl", 3).decisions
    assert offline[0].model_evaluations > 100 and {d.model_evaluations for d in offline[1:]} == {0}
    exploring = closed_loop("online_rl", 3, epsilon=1.0, density=1.0).decisions
    # 64 neighbours, then an episode of up to d = 5 actions from each (none once they are
    # all at the goal, at the very end)
    assert all(d.model_evaluations >= 64 for d in exploring[1:])
    assert all(d.model_evaluations > 64 * 5 for d in exploring[1:10])
    idle = closed_loop("online_rl", 3, epsilon=0.0).decisions
    assert {d.model_evaluations for d in idle[1:]} == {0}


def test_a_delayed_diagnosis_switches_the_model_at_its_step():
    controller = registry.build("offline_rl")
    controller.reset(0)
    controller.diagnose(model.paper_scenario(2, onset_step=3))
    levels = model.initial_levels()
    spent = [controller.act(levels, k).model_evaluations for k in range(5)]
    assert spent[0] > 0 and spent[1] == spent[2] == 0   # learnt on the nominal model
    assert spent[3] > 0 and spent[4] == 0               # relearnt once the fault is known
    assert controller.predict.scenario == model.paper_scenario(2)


def test_reset_restores_the_initial_state():
    controller = registry.build("online_rl", epsilon=1.0)
    controller.reset(1)
    controller.diagnose(model.paper_scenario(4))
    first = [controller.act(model.initial_levels(), k).action for k in range(3)]
    learnt = controller.weights.copy()
    controller.reset(1)
    np.testing.assert_array_equal(controller.weights, np.ones(7))
    controller.diagnose(model.paper_scenario(4))
    assert [controller.act(model.initial_levels(), k).action for k in range(3)] == first
    np.testing.assert_array_equal(controller.weights, learnt)


def test_grid_start_states_are_distinct_grid_states_spread_over_the_grid():
    indices = grid_start_indices(1e-2, np.random.default_rng(0))
    assert len(indices) == 10_000 == len(np.unique(indices))      # drawn without repeats
    assert indices.min() >= 0 and indices.max() < GRID_SIZE
    starts = grid_start_states(1e-2, np.random.default_rng(0))
    assert starts.shape == (10_000, 6) and np.isin(starts, GRID_LEVELS).all()
    # spread: every tank takes each of the five levels about a fifth of the time
    shares = (starts[:, :, None] == GRID_LEVELS).mean(axis=0)
    np.testing.assert_allclose(shares, 0.2, atol=0.02)


def test_a_quarter_of_start_up_draws_repeat_a_level_vector():
    """The grid's states are levels x valves; the valves are dropped (they change neither
    phi nor the dynamics), so two distinct grid states can share their levels. With 100
    draws from 5^6 = 15,625 level vectors, P(some repeat) = 1 - exp(-100 * 99 / 2 / 15,625)
    = 0.27: about a quarter of the seeds start two episodes from the same levels."""
    repeats = np.mean([len(np.unique(grid_start_states(1e-4, np.random.default_rng(seed)),
                                     axis=0)) < 100 for seed in range(400)])
    assert 0.20 < repeats < 0.34, repeats


def test_config_files_hold_table_1_and_every_parameter():
    table_1 = {"mpc": {"horizon": 1, "density": 1.0},
               "offline_rl": {"alpha": 0.1, "gamma": 0.75, "depth": 30, "lookahead": 10},
               "online_rl": {"alpha": 0.1, "gamma": 0.75, "depth": 5, "lookahead": 5,
                             "epsilon": 0.4, "density": 0.5}}
    for kind in registry.BUILT_IN:
        values = yaml.safe_load((CONFIG / f"{kind}.yaml").read_text())[kind]["ros__parameters"]
        assert values == registry.defaults(kind), kind
        assert table_1.get(kind, {}).items() <= values.items(), kind


def test_unknown_and_inconsistent_parameters_are_refused():
    with pytest.raises(ValueError, match="horizon"):
        registry.build("online_rl", horizon=2)
    with pytest.raises(ValueError, match="lookahead"):
        registry.build("online_rl", depth=3, lookahead=4)


def test_build_refuses_a_plugins_value_out_of_its_tables_bounds(monkeypatch):
    """In-process as the node and the campaign do: the table's bounds, in the same words."""
    from c130_ftc_controllers.controller import NoControl

    held = []
    plugin = registry.ControllerSpec(
        (Param("hold", 1, "steps a choice is held", bounds=(1, 10)),),
        lambda v: held.append(v["hold"]) or NoControl(**registry.common_arguments(v)))
    monkeypatch.setattr(registry, "controllers", lambda: {**registry.BUILT_IN,
                                                          "my_greedy": plugin})
    registry.build("my_greedy", hold=10)
    assert held == [10]
    with pytest.raises(ParameterError) as refused:
        registry.build("my_greedy", hold=20)
    assert str(refused.value) == \
        "my_greedy: parameter 'hold' is 20; it must be an integer in [1, 10]"
    with pytest.raises(ParameterError) as common:
        registry.build("my_greedy", dt=0.0)
    assert str(common.value) == \
        "my_greedy: parameter 'dt' is 0.0; it must be a number in [0.001, 60.0]"
    assert held == [10]  # nothing refused was built


def test_online_rl_explores_from_the_neighbours_its_draws_keep():
    """Algorithm 4: with probability epsilon a step explores; each of the 64 neighbours
    T(s, a) then starts an episode when its own draw is below rho. Replayed by hand from
    a copy of the controller's generator."""
    controller = registry.build("online_rl", epsilon=0.6, density=0.3)
    controller.reset(0)
    controller.diagnose(model.paper_scenario(2))
    controller.act(model.initial_levels(), 0)          # start-up learning happens here
    started = []
    controller.learn = started.append
    levels = np.array([70.0, 85, 90, 60, 75, 80])
    explored = 0
    for _ in range(40):
        replay = np.random.default_rng()
        replay.bit_generator.state = controller.rng.bit_generator.state
        controller.choose(levels)
        if replay.random() < 0.6:
            kept = replay.random(64) < 0.3
            expected = model.step(levels, model.ACTIONS, model.paper_scenario(2).effects())[kept]
            np.testing.assert_array_equal(started.pop(), expected)
            explored += 1
        assert started == []
    assert 14 <= explored <= 34                          # about 0.6 of 40


@pytest.mark.parametrize("kind", ["mpc", "online_rl"])
def test_any_controller_runs_in_the_environment_as_it_runs_on_the_plant(kind):
    env = gymnasium.make(ENV_ID, fault=4, noise_sigma=0.02)
    episode = run_in_env(registry.build(kind), env, seed=9)
    trial = simulate(registry.build(kind), model.paper_scenario(4), NoiseSpec(0.02), plant_seed=9)
    np.testing.assert_array_equal(episode["true_levels"], trial.true_levels)
    assert list(episode["actions"]) == [d.action for d in trial.decisions]


@pytest.mark.parametrize("kind", ["mpc", "online_rl"])
def test_a_controller_runs_in_the_environment_in_time_as_on_the_plant(kind):
    # four substeps a step, commands half a step late, the diagnosis a step late
    time = {"plant_dt": 0.25, "control_period": 1.0, "command_delay": 0.5}
    env = gymnasium.make(ENV_ID, fault=2, noise_sigma=0.02, detection_delay=1, **time)
    episode = run_in_env(registry.build(kind), env, seed=9)
    trial = simulate(registry.build(kind), model.paper_scenario(2), NoiseSpec(0.02),
                     plant_seed=9, dt=0.25, detection_delay=1, control_period=1.0,
                     command_delay=0.5)
    ends = [*range(0, len(trial.true_levels) - 1, 4), len(trial.true_levels) - 1]
    np.testing.assert_array_equal(episode["true_levels"], trial.true_levels[ends])
    assert list(episode["actions"]) == [d.action for d in trial.decisions]


def test_a_wrong_diagnosis_makes_the_controller_predict_another_leak():
    right = simulate(registry.build("mpc"), model.paper_scenario(1), plant_seed=2)
    controller = registry.build("mpc")
    wrong = simulate(controller, model.paper_scenario(1), plant_seed=2, diagnosed_fault=6)
    assert controller.predict.scenario == model.paper_scenario(6)
    assert not np.array_equal(right.valves, wrong.valves)
    for true, told in ((3, 4), (4, 3), (5, 6), (0, 0)):  # -2: the neighbour is blamed
        neighbour = registry.build("mpc")
        simulate(neighbour, model.paper_scenario(true), plant_seed=2, diagnosed_fault=-2)
        assert neighbour.predict.scenario == model.paper_scenario(told)
    late = registry.build("mpc")
    simulate(late, model.paper_scenario(1), plant_seed=2, detection_delay=4)
    assert late.diagnosis.onset == 4 and late.predict.scenario == model.paper_scenario(1)


def test_mpc_predicts_with_the_diagnosed_stuck_valve_and_failed_pump():
    """Told V1 is stuck closed, MPC's look-ahead forces it: every action it weighs behaves
    as its twin with V1 closed, so the choice moves no fuel through V1; told T1's pump has
    failed, it predicts T1 unpumped."""
    controller = registry.build("mpc")
    controller.reset(0)
    controller.diagnose(model.parse("valve_stuck_closed V1 + pump_failure T1"))
    levels = np.array([80.0, 40, 60, 60, 70, 90])
    controller.act(levels, 0)
    predicted = controller.predict(levels, model.ACTIONS)
    closed_v1 = model.ACTIONS.copy()
    closed_v1[:, 0] = 0
    np.testing.assert_array_equal(predicted, model.step(
        levels, closed_v1, model.parse("pump_failure T1").effects()))
    assert (predicted[:, 0] == levels[0]).all()            # T1 neither pumped nor moved


class RefusesPumps(AllOpen):
    """A controller (a user's, say) that cannot act on a failed pump."""

    def refusal(self, scenario):
        return "refuses pumps" if scenario.of_kind("pump_failure") else ""


def test_a_controller_that_cannot_act_on_a_scenario_refuses_it_in_one_line():
    run = simulate(RefusesPumps(), "pump_failure T1")
    assert run.refused == "refuses pumps"
    assert len(run.valves) == 0 and len(run.true_levels) == 1
    assert not simulate(RefusesPumps(), "leak T2 + sensor_stuck T1").refused


def test_a_nominal_diagnosis_predicts_with_the_default_magnitude():
    controller = registry.build("mpc")
    simulate(controller, "leak T1 F=16", diagnosed_fault="nominal")
    assert controller.predict.scenario == model.parse("leak T1")
