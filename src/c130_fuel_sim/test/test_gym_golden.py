"""Both environments against the outputs they gave before they were compiled
(``data/gym_golden.npz``, recorded from commit 4098e84's Python environments): every
observation, reward, end and info, bit for bit, for a few seeds, fault options and noise
modes, through resets with and without seeds, autoresets and truncations.

    python src/c130_fuel_sim/test/test_gym_golden.py --record   # rewrites the file
"""
import argparse
import pathlib

import gymnasium
import numpy as np
import pytest

from c130_fuel_sim.gym_env import ENV_ID, SCENARIO_ENV_ID

GOLDEN = pathlib.Path(__file__).parent / "data" / "gym_golden.npz"

MIXED = ("none", "pump_failure T1 onset=2", "leak T2 onset=4 + sensor_stuck T4",
         "valve_stuck_closed V1 + leak T1 F=4",
         "sensor_bias T3 b=-5 onset=3 + valve_degraded V4 k=0.5",
         "valve_stuck_open VLA + pump_failure T4 onset=6 + sensor_bias T1")
#: (name, environment id, options, the options of each later reset)
CASES = [
    ("paper_sensor", ENV_ID, {"noise_sigma": 0.05}, [{}, {}, {}]),
    ("paper_process_delayed", ENV_ID, {"noise_sigma": 0.05, "noise_mode": "process",
                                       "detection_delay": 2, "onset_step": 3,
                                       "leak_constant": 4.0}, [{}, {"fault": 6}, {}]),
    # recorded when an onset counted steps as onset=5: step 5 at dt 0.5 is the time 2.5
    # (the file's fault names say so since; every number is as recorded)
    ("paper_stuck_sensor", ENV_ID, {"fault": "leak T2 + sensor_stuck T4 onset=2.5",
                                    "noise_sigma": 0.02, "dt": 0.5},
     [{"noise_sigma": 0.0}, {"fault": "leak TRA + sensor_bias T1 b=-3"}]),
    ("scenarios_sensor", SCENARIO_ENV_ID, {"faults": MIXED, "noise_sigma": 0.02,
                                           "detection_delay": 1}, [{}, {}, {}, {}]),
    ("scenarios_process", SCENARIO_ENV_ID, {"faults": MIXED, "noise_sigma": 0.05,
                                            "noise_mode": "process"},
     [{"fault": MIXED[5]}, {"noise_sigma": 0.0}, {}]),
]
SINGLE_SEED, VECTOR_SEED, N = 17, 40, 5
VECTOR_STEPS = (70, 40)
RESEEDS = [3, 2**32 + 5, 11, 0, 2**40]


def _record(store: dict, prefix: str, steps: list) -> None:
    """Each step's (obs, reward, terminated, truncated, info) as arrays under ``prefix``."""
    obs, reward, terminated, truncated, info = zip(*steps)
    store[f"{prefix}obs"] = np.array(obs)
    store[f"{prefix}reward"] = np.array(reward, dtype=float)
    store[f"{prefix}terminated"] = np.array(terminated, dtype=bool)
    store[f"{prefix}truncated"] = np.array(truncated, dtype=bool)
    for key in ("true_levels", "imbalance", "plant_seed"):
        store[f"{prefix}{key}"] = np.array([i[key] for i in info])
    store[f"{prefix}fault"] = np.array([i["fault"] for i in info], dtype=str)


def single_outputs(env_id, options, later) -> dict:
    """Episodes to their end with random actions: one reset with a seed, then ``later``."""
    env = gymnasium.make(env_id, **options)
    actions = np.random.default_rng(5).integers(0, 64, 10_000).tolist()
    steps, k = [], 0
    for episode, reset_options in enumerate([None, *later]):
        obs, info = env.reset(seed=SINGLE_SEED if episode == 0 else None,
                              options=reset_options)
        steps.append((obs, 0.0, False, False, info))
        terminated = truncated = False
        while not (terminated or truncated):
            obs, reward, terminated, truncated, info = env.step(actions[k])
            steps.append((obs, reward, terminated, truncated, info))
            k += 1
    store: dict = {}
    _record(store, "", steps)
    return store


def vector_outputs(env_id, options) -> dict:
    """N trials through autoresets and truncations (at 12 steps), a reset with a seed
    and a fault per sub-environment, more steps, then a reset with no seed."""
    vector = gymnasium.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point",
                                max_episode_steps=12 if "process" in str(options) else 10_000,
                                **options)
    actions = np.random.default_rng(6).integers(0, 64, (sum(VECTOR_STEPS) + 10, N))
    faults = options.get("faults", range(7))
    plan = [({"seed": VECTOR_SEED}, VECTOR_STEPS[0]),
            ({"seed": RESEEDS, "options": {"fault": [list(faults)[k % len(faults)]
                                                     for k in range(N)]}}, VECTOR_STEPS[1]),
            ({}, 10)]
    steps, k = [], 0
    for reset_arguments, count in plan:
        obs, info = vector.reset(**reset_arguments)
        steps.append((obs, np.zeros(N), np.zeros(N, bool), np.zeros(N, bool), info))
        for _ in range(count):
            steps.append(vector.step(actions[k]))
            k += 1
    store: dict = {}
    _record(store, "", steps)
    return store


def outputs() -> dict:
    store = {}
    for name, env_id, options, later in CASES:
        for key, value in single_outputs(env_id, options, later).items():
            store[f"single/{name}/{key}"] = value
        for key, value in vector_outputs(env_id, options).items():
            store[f"vector/{name}/{key}"] = value
    return store


def assert_bits_equal(value, golden, key) -> None:
    """Equal bit for bit: doubles compared as their 64 bits (-0.0 is not 0.0)."""
    value = np.asarray(value)
    assert value.dtype == golden.dtype and value.shape == golden.shape, key
    if value.dtype == np.float64:
        value, golden = value.view(np.uint64), golden.view(np.uint64)
    np.testing.assert_array_equal(value, golden, err_msg=key)


@pytest.fixture(scope="module")
def golden():
    with np.load(GOLDEN) as data:
        return dict(data)


@pytest.mark.parametrize("name, env_id, options, later", CASES, ids=[c[0] for c in CASES])
def test_the_single_environment_gives_its_recorded_outputs(golden, name, env_id, options,
                                                           later):
    for key, value in single_outputs(env_id, options, later).items():
        assert_bits_equal(value, golden[f"single/{name}/{key}"], key)


@pytest.mark.parametrize("name, env_id, options, later", CASES, ids=[c[0] for c in CASES])
def test_the_vector_environment_gives_its_recorded_outputs(golden, name, env_id, options,
                                                           later):
    for key, value in vector_outputs(env_id, options).items():
        assert_bits_equal(value, golden[f"vector/{name}/{key}"], key)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="record the environments' outputs")
    parser.add_argument("--record", action="store_true", required=True)
    parser.parse_args()
    GOLDEN.parent.mkdir(exist_ok=True)
    np.savez_compressed(GOLDEN, **outputs())
    print(f"wrote {GOLDEN} ({GOLDEN.stat().st_size:,} bytes)")
