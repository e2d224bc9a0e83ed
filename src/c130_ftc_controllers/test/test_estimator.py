"""The level estimator against the plant it estimates."""
import numpy as np
import pytest

from c130_fuel_sim import model
from c130_fuel_sim.plant import NoiseSpec
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import simulate
from c130_ftc_controllers.estimator import EstimatorConfig, LevelEstimator


def run(fault, noise, config, seed=0, delay=0, kind="mpc"):
    return simulate(registry.build(kind), model.paper_scenario(fault), noise, plant_seed=seed,
                    detection_delay=delay, estimator=LevelEstimator(config))


@pytest.mark.parametrize("fault", range(7))
def test_on_a_noiseless_plant_the_estimate_is_the_true_level(fault):
    result = run(fault, NoiseSpec(), EstimatorConfig())
    np.testing.assert_allclose(result.shown_levels, result.true_levels, atol=1e-9)


def test_with_sensor_noise_its_error_is_a_tenth_of_the_measurements():
    raw, estimated = [], []
    for seed in range(10):
        result = run(seed % 7, NoiseSpec(0.1), EstimatorConfig(sensor_noise_sigma=0.1), seed)
        truth = result.true_levels
        raw.append(np.abs(result.measured_levels - truth).mean())
        estimated.append(np.abs(result.shown_levels - truth).mean())
    # measured here: raw about 3.9, estimated about 0.01 (a correct, timely diagnosis)
    assert np.mean(estimated) < np.mean(raw) / 10


def test_a_late_diagnosis_resets_the_belief_in_the_leaking_tank():
    """Five steps of an unknown leak leave the model's T1 far off; at the diagnosis the
    filter stops trusting its T1 and takes it from the sensors."""
    config = EstimatorConfig(sensor_noise_sigma=0.02)
    result = run(1, NoiseSpec(0.02), config, delay=5, kind="all_open")
    error = np.abs(result.shown_levels - result.true_levels)[:, 0]
    assert error[4] > 5.0            # before the diagnosis: the model knows no leak
    assert error[6:].max() < 1.5     # after it: within the sensors' noise (2% of 100)


def test_the_first_estimate_is_the_known_fuel_load():
    estimator = LevelEstimator(EstimatorConfig(sensor_noise_sigma=0.1))
    assert np.array_equal(estimator.estimate(np.full(6, 80.0), np.zeros(6), 0),
                          model.initial_levels())


def test_estimates_go_forward_in_steps_only():
    estimator = LevelEstimator()
    estimator.estimate(model.initial_levels(), np.zeros(6), 0)
    with pytest.raises(ValueError, match="step 0 is not after step 0"):
        estimator.estimate(model.initial_levels(), np.zeros(6), 0)
