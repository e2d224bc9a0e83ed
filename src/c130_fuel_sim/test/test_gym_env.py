"""The Gymnasium environment over the model core."""
import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from c130_fuel_sim import faults, model
from c130_fuel_sim.gym_env import ENV_ID, SCENARIO_ENV_ID, C130FuelEnv
from c130_fuel_sim.plant import FuelPlant, NoiseSpec, run_trial


# The observation's bounds are infinite on purpose (multiplicative sensor noise is
# unbounded); the checker warns of that and of nothing else.
@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value")
def test_the_environment_passes_gymnasiums_checker():
    check_env(gymnasium.make(ENV_ID, fault=3, noise_sigma=0.05).unwrapped)
    check_env(gymnasium.make(ENV_ID, noise_sigma=0.02, noise_mode="process",
                             detection_delay=2).unwrapped)


def test_spaces_observation_reward_and_termination_by_hand():
    env = gymnasium.make(ENV_ID, fault=1)
    assert env.action_space == gymnasium.spaces.Discrete(64)
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(obs, [100] * 6 + [0, 1, 0, 0, 0, 0, 0])  # told: fault 1
    obs, reward, terminated, truncated, info = env.step(0)   # all closed: see test_model
    np.testing.assert_allclose(info["true_levels"], [90 - 90 / 8, 100, 100, 100, 100, 90])
    assert reward == pytest.approx(info["true_levels"].sum() / 600
                                   + 1 / (1 + model.imbalance(info["true_levels"])))
    assert info["imbalance"] == pytest.approx(abs(3 * (90 - 90 / 8) - 3 * 90))
    steps = 1
    while not terminated:
        obs, reward, terminated, truncated, info = env.step(63)
        steps += 1
    # 27 steps: the open valves keep refilling the leaking T1 from the other tanks, so more
    # fuel leaks and the trial ends two steps before the all-closed one (29, test_model)
    assert model.is_terminal(info["true_levels"]) and not truncated and steps == 27


def test_an_episode_equals_the_plants_trial_with_the_same_seed_and_actions():
    actions = np.random.default_rng(4).integers(0, 64, 40)
    for mode in ("sensor", "process"):
        env = C130FuelEnv(fault=5, noise_sigma=0.05, noise_mode=mode)
        obs, info = env.reset(seed=21)
        measured, true = [obs[:6]], [info["true_levels"]]
        for action in actions:
            obs, _, terminated, _, info = env.step(action)
            measured.append(obs[:6])
            true.append(info["true_levels"])
            if terminated:
                break
        plant = FuelPlant(noise=NoiseSpec(0.05, mode), scenario=model.parse(5), seed=21)
        run = run_trial(plant, lambda m, k: model.ACTIONS[actions[k]])
        np.testing.assert_array_equal(np.array(true), run["true_levels"])
        np.testing.assert_array_equal(np.array(measured)[:-1], run["measured_levels"])


def test_a_delayed_diagnosis_is_told_from_its_step_and_faults_are_drawn_from_the_set():
    env = C130FuelEnv(fault=2, onset_step=1, detection_delay=2)
    obs, _ = env.reset(seed=0)
    told = [int(np.argmax(obs[6:]))]
    for _ in range(4):
        obs, *_ = env.step(0)
        told.append(int(np.argmax(obs[6:])))
    assert told == [0, 0, 0, 2, 2]
    drawn = {C130FuelEnv(faults=(4, 6)).reset(seed=s)[1]["fault"] for s in range(20)}
    assert drawn == {"leak TRA", "leak T4"}
    _, info = env.reset(seed=1, options={"fault": 6, "leak_constant": 4.0})
    assert info["fault"] == "leak T4 F=4 onset=1" and env.scenario.leak.magnitude == 4.0


def test_a_trial_is_stepped_until_it_ends_and_no_further():
    """Every pump failed: no fuel can be drawn, the trial is over at its first state, as
    the plant's is; a numpy integer is an action as a Python one is."""
    env = C130FuelEnv(fault=" + ".join(f"pump_failure {t}" for t in model.TANKS),
                      observe="scenario")
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="the trial has ended"):
        env.step(np.int64(3))
    plant = FuelPlant(scenario=env.scenario)
    assert plant.done
    env = C130FuelEnv(fault=1)
    env.reset(seed=0)
    terminated = False
    while not terminated:
        _, _, terminated, _, _ = env.step(np.int64(63))
    assert env.plant.step_index == 27
    with pytest.raises(RuntimeError, match="the trial has ended"):
        env.step(0)


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match="unknown option 'nosie_sigma'"):
        C130FuelEnv().reset(options={"nosie_sigma": 0.1})
    with pytest.raises(ValueError, match="fault"):
        C130FuelEnv(fault=9)
    with pytest.raises(ValueError, match="not one of the 64"):
        env = C130FuelEnv()
        env.reset(seed=0)
        env.step(64)
    with pytest.raises(ValueError, match="not one of the 64"):
        env.step(np.int64(-1))


def test_the_paper_observation_refuses_a_scenario_it_cannot_tell_and_v1_tells_it():
    with pytest.raises(ValueError, match="C130FuelFaults-v0"):
        C130FuelEnv(fault="pump_failure T1")
    # a sensor fault is in the levels: the paper's observation tells the leak beside it
    obs, _ = C130FuelEnv(fault="leak T2 + sensor_stuck T4").reset(seed=0)
    np.testing.assert_array_equal(obs, [100] * 6 + [0, 0, 1, 0, 0, 0, 0])
    env = gymnasium.make(SCENARIO_ENV_ID, fault="pump_failure T1 + valve_degraded V4 k=0.5",
                         detection_delay=1)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (6 + faults.N_FEATURES,)
    np.testing.assert_array_equal(obs[6:], 0)             # not yet diagnosed
    obs, *_ = env.step(0)
    told = obs[6:].reshape(6, len(faults.FEATURES_PER_COMPONENT))
    expected = np.zeros_like(told)
    expected[0, faults.FEATURES_PER_COMPONENT.index("pump_failure")] = 1.0
    expected[5, faults.FEATURES_PER_COMPONENT.index("valve_degraded")] = 0.5
    np.testing.assert_array_equal(told, expected)


@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value")
def test_the_scenario_environment_passes_gymnasiums_checker():
    check_env(gymnasium.make(SCENARIO_ENV_ID, fault="sensor_bias T1 + leak T4 onset=3",
                             noise_sigma=0.05).unwrapped)


VECTOR_CASES = [
    (ENV_ID, {"noise_sigma": 0.05}),
    (ENV_ID, {"noise_sigma": 0.05, "noise_mode": "process", "detection_delay": 2,
              "onset_step": 3}),
    (SCENARIO_ENV_ID, {"noise_sigma": 0.02, "faults": (
        "none", "pump_failure T1", "leak T2 onset=4 + sensor_stuck T4",
        "valve_stuck_closed V1 + leak T1 F=4")}),
    # in time: three substeps a step, commands more than a step late, onsets inside steps
    (SCENARIO_ENV_ID, {"noise_sigma": 0.05, "plant_dt": 0.25, "control_period": 0.75,
                       "command_delay": 1.0, "detection_delay": 1, "faults": (
                           "leak T1 onset=1.5", "pump_failure T4 onset=2.25",
                           "leak T2 onset=0.5 + sensor_stuck T3 onset=2.6")}),
]


#: (plant_dt, control_period, command_delay)
TIMES = [(0.25, 1.0, 0.0),   # four substeps a step
         (0.5, 1.5, 0.75),   # a command due between two substeps: from the next one
         (1.0, 1.0, 2.5),    # commands more than a step late: two wait at once
         (0.25, 0.5, 1.0)]


@pytest.mark.parametrize("plant_dt, period, delay", TIMES)
def test_an_episode_in_time_equals_the_plants_trial_stepping_at_its_period(plant_dt, period,
                                                                           delay):
    """The plant's substeps, measured every period, commands late by the delay; onsets
    inside periods; the diagnosis a period late; at a period of 1.5 the last period is
    short (the trial ends at substep 50 of 0.5, two into its 17th period)."""
    scenario = "leak T2 onset=1.25 + sensor_stuck T4 onset=2.6"
    actions = np.random.default_rng(4).integers(0, 64, 200)
    env = C130FuelEnv(fault=scenario, noise_sigma=0.05, detection_delay=1, plant_dt=plant_dt,
                      control_period=period, command_delay=delay)
    obs, info = env.reset(seed=21)
    measured, true, rewards, told = [obs[:6]], [info["true_levels"]], [], [obs[6:]]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        measured.append(obs[:6])
        true.append(info["true_levels"])
        rewards.append(reward)
        told.append(obs[6:])
        if terminated:
            break
    plant = FuelPlant(noise=NoiseSpec(0.05), plant_dt=plant_dt, scenario=model.parse(scenario),
                      seed=21, control_period=period)
    run = run_trial(plant, lambda m, k: model.ACTIONS[actions[k]], delay=delay)
    ends = [*range(0, plant.substep, plant.substeps), plant.substep]  # the measurements
    np.testing.assert_array_equal(np.array(true), run["true_levels"][ends])
    np.testing.assert_array_equal(np.array(measured)[:-1], run["measured_levels"])
    np.testing.assert_array_equal(measured[-1], plant.measure())  # the trial's end's
    np.testing.assert_array_equal(rewards, model.reward(run["true_levels"][ends[1:]]))
    assert env.plant.step_index == plant.step_index == len(rewards)
    assert period != 1.5 or plant.substep % plant.substeps == 2
    # the leak is told from the first measurement at or after its onset and a period
    assert [int(np.argmax(t)) for t in told] == [
        2 if end * plant_dt >= 1.25 + period - 1e-9 else 0 for end in ends]


def test_a_late_command_applies_from_the_first_substep_at_or_after_its_time_by_hand():
    # plant_dt 0.5, a step of 1, a delay of 0.75: the command decided at t applies from
    # t + 1 (no substep starts at t + 0.75), all valves closed before the first; so the
    # steps' substeps hold: closed, closed | 63, 63 | 62, 62 | 0, 0
    env = C130FuelEnv(fault=1, plant_dt=0.5, control_period=1.0, command_delay=0.75)
    env.reset(seed=0)
    expected, leak = model.initial_levels(), model.paper_scenario(1)
    for action, held in ((63, 0), (62, 63), (0, 62), (0, 0)):
        for _ in range(2):
            expected = model.step(expected, model.ACTIONS[held], leak.effects(), 0.5)
        np.testing.assert_array_equal(env.step(action)[4]["true_levels"], expected)


def test_a_vector_trial_is_truncated_at_its_steps_not_its_substeps():
    vector = gymnasium.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                                max_episode_steps=5, fault=0, plant_dt=0.25,
                                control_period=1.0)
    vector.reset(seed=0)
    truncated = [vector.step(np.zeros(2, dtype=int))[3].tolist() for _ in range(5)]
    assert truncated == [[False, False]] * 4 + [[True, True]]


@pytest.mark.parametrize("options, named", [
    ({"plant_dt": 0.25, "control_period": 0.3}, "control_period"),
    ({"control_period": 0.5}, "control_period"),
    ({"command_delay": -0.5}, "command_delay"),
    ({"plant_dt": 0.0}, "plant_dt"),
    ({"dt": 0.5, "plant_dt": 0.25}, "plant_dt"),
    ({"noise_sigma": 0.05, "noise_mode": "process", "plant_dt": 0.5}, "process"),
    ({"noise_sigma": 0.05, "noise_mode": "process", "control_period": 2.0}, "process"),
])
def test_bad_times_are_refused_naming_the_option(options, named):
    with pytest.raises(ValueError, match=named):
        C130FuelEnv(**options)
    with pytest.raises(ValueError, match=named):
        C130FuelEnv().reset(seed=0, options=options)
    with pytest.raises(ValueError, match=named):
        gymnasium.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                           **options)


def test_dt_is_plant_dts_older_name():
    episodes = []
    for options in ({"dt": 0.5}, {"plant_dt": 0.5}):
        env = C130FuelEnv(fault=2, noise_sigma=0.05, **options)
        env.reset(seed=3)
        episodes.append([env.step(a)[0] for a in range(20)])
    np.testing.assert_array_equal(*episodes)
    assert C130FuelEnv().reset(options={"dt": 0.25})[0] is not None


@pytest.mark.parametrize("env_id, options", VECTOR_CASES)
def test_each_vector_sub_environment_equals_the_single_environment_with_its_seed(env_id,
                                                                                   options):
    """N trials at once, through several autoresets: every observation, reward, end and
    info of sub-environment i equals those of a single environment reset with seed + i
    (and reset again, without a seed, when its trial ends)."""
    n = 6
    vector = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                                **options)
    singles = [gymnasium.make(env_id, **options) for _ in range(n)]
    obs, info = vector.reset(seed=40)
    np.testing.assert_array_equal(obs, [s.reset(seed=40 + i)[0] for i, s in enumerate(singles)])
    actions = np.random.default_rng(1).integers(0, 64, (100, n))
    ended, trials = np.zeros(n, dtype=bool), 0
    for step in range(100):
        obs, reward, terminated, truncated, info = vector.step(actions[step])
        for i, single in enumerate(singles):
            if ended[i]:   # the next-step autoreset: a new trial, the action unused
                expected, single_info = single.reset()
                expected_reward, expected_end = 0.0, False
            else:
                expected, expected_reward, expected_end, _, single_info = \
                    single.step(int(actions[step, i]))
            np.testing.assert_array_equal(obs[i], expected)
            assert (reward[i], terminated[i]) == (expected_reward, expected_end), (step, i)
            np.testing.assert_array_equal(info["true_levels"][i], single_info["true_levels"])
            assert info["fault"][i] == single_info["fault"]
            assert info["plant_seed"][i] == single_info["plant_seed"]
        trials += int(terminated.sum())
        ended = terminated | truncated
    assert trials >= n  # every sub-environment went through at least one autoreset


def test_a_vector_reset_takes_a_seed_and_a_fault_per_sub_environment():
    vector = gymnasium.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point")
    seeds, faults = [7, 3, 11], [2, "leak T4", 0]
    obs, info = vector.reset(seed=seeds, options={"fault": faults})
    for i, (seed, fault) in enumerate(zip(seeds, faults)):
        expected, single_info = gymnasium.make(ENV_ID).reset(seed=seed,
                                                             options={"fault": fault})
        np.testing.assert_array_equal(obs[i], expected)
        assert (info["fault"][i], info["plant_seed"][i]) == (single_info["fault"], seed)
    with pytest.raises(ValueError, match="fault: 2 faults for 3 sub-environments"):
        vector.reset(seed=seeds, options={"fault": [1, 2]})


@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value")
def test_the_vector_environment_passes_gymnasiums_vector_checks():
    vector = gymnasium.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point")
    assert vector.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    obs, info = vector.reset(seed=0)
    assert vector.observation_space.contains(obs) and obs.shape == (4, 13)
    assert vector.single_action_space == gymnasium.spaces.Discrete(64)
    assert set(info) >= {"true_levels", "_true_levels", "fault", "_fault"}
    obs, reward, terminated, truncated, info = vector.step(vector.action_space.sample())
    assert obs.shape == (4, 13) and reward.shape == terminated.shape == truncated.shape == (4,)
    with pytest.raises(ValueError, match="not 4 of the 64"):
        vector.step(np.array([0, 1, 2, 64]))


def test_the_vector_step_fills_buffers_made_once_and_returns_copies():
    """As Stable-Baselines3's DummyVecEnv: the step writes into arrays made with the
    environment, and what it returns is the caller's, untouched by later steps."""
    vector = gymnasium.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point",
                                noise_sigma=0.05).unwrapped
    vector.reset(seed=0)
    buffers = (vector._obs, vector._reward, vector._terminated, vector._truncated,
               vector.state[0])
    first = vector.step(np.arange(4))
    kept = [np.copy(first[0]), np.copy(first[1]), np.copy(first[4]["true_levels"])]
    for step in range(40):
        vector.step(np.full(4, step % 64))
    for array, copy in zip((first[0], first[1], first[4]["true_levels"]), kept):
        np.testing.assert_array_equal(array, copy)
    assert all(a is b for a, b in zip(buffers, (vector._obs, vector._reward,
                                                vector._terminated, vector._truncated,
                                                vector.state[0])))
    with pytest.raises(ValueError, match="not 4 of the 64"):
        vector.step(np.array([0.0, 1.0, 2.0, 3.0]))  # floats, as MultiDiscrete refuses them
