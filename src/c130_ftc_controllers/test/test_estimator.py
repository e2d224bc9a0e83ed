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


def test_with_sensor_noise_its_error_is_under_a_250th_of_the_measurements():
    raw, estimated = [], []
    for seed in range(10):
        result = run(seed % 7, NoiseSpec(0.1), EstimatorConfig(sensor_noise_sigma=0.1), seed)
        truth = result.true_levels
        raw.append(np.abs(result.measured_levels - truth).mean())
        estimated.append(np.abs(result.shown_levels - truth).mean())
    # Measured here: raw 3.65, estimated 0.0105, a ratio of 348 (a correct, timely
    # diagnosis; trial by trial 144 to 594). The trials are seeded, so the ratio is the
    # same on every run: 250 leaves room for a change of the model's rounding, not for an
    # estimator 1.4 times worse.
    assert np.mean(estimated) < np.mean(raw) / 250, (np.mean(raw), np.mean(estimated))


def test_a_late_diagnosis_resets_the_belief_in_the_leaking_tank():
    """Five steps of an unknown leak leave the model's T1 far off (the outlier gate off,
    which would catch it: the next test); at the diagnosis the filter stops trusting its
    T1 and takes it from the sensors."""
    config = EstimatorConfig(sensor_noise_sigma=0.02, outlier_gate=0.0)
    result = run(1, NoiseSpec(0.02), config, delay=5, kind="all_open")
    error = np.abs(result.shown_levels - result.true_levels)[:, 0]
    assert error[4] > 5.0            # before the diagnosis: the model knows no leak
    assert error[6:].max() < 1.5     # after it: within the sensors' noise (2% of 100)


def test_an_undiagnosed_leak_trips_the_outlier_gate_and_the_filter_follows_the_sensors():
    """Told nothing, the filter sees T1 fall by a leak's 11 a step against the sensors'
    2: no noise explains it, so it takes T1 from the sensor (the gate is 5 sigma: at the
    first step of this trial the surprise is 9.15 against 9.17, just inside; from the
    second on, beyond) instead of its model, which drifts 5 units a step further."""
    result = run(1, NoiseSpec(0.02), EstimatorConfig(sensor_noise_sigma=0.02), delay=5,
                 kind="all_open")
    gated = np.abs(result.shown_levels - result.true_levels)[2:6, 0]
    blind = np.abs(run(1, NoiseSpec(0.02), EstimatorConfig(sensor_noise_sigma=0.02,
                                                           outlier_gate=0.0), delay=5,
                       kind="all_open").shown_levels[2:6, 0] - result.true_levels[2:6, 0])
    assert gated.max() < 3.5 < 15.0 < blind.max(), (gated, blind)


def test_the_first_estimate_is_the_known_fuel_load():
    estimator = LevelEstimator(EstimatorConfig(sensor_noise_sigma=0.1))
    assert np.array_equal(estimator.estimate(np.full(6, 80.0), np.zeros(6), 0),
                          model.initial_levels())


def test_estimates_go_forward_in_steps_only():
    estimator = LevelEstimator()
    estimator.estimate(model.initial_levels(), np.zeros(6), 0)
    with pytest.raises(ValueError, match="step 0 is not after step 0"):
        estimator.estimate(model.initial_levels(), np.zeros(6), 0)


@pytest.mark.parametrize("sensor", ["sensor_stuck T4", "sensor_bias T4 b=25",
                                    "sensor_bias T1 b=-40"])
def test_a_diagnosed_sensor_fault_is_left_out_or_corrected(sensor):
    """The stuck sensor is left out (the model carries its tank), the bias taken off (or
    the sensor left out where a negative bias cut its reading to 0): on a noiseless plant
    the estimate is still the true level, and with noise it stays as close as without the
    fault (a sensor fewer: measured here, at most 0.02 more mean error)."""
    noiseless = simulate(registry.build("mpc"), f"leak T1 + {sensor}",
                         estimator=LevelEstimator(EstimatorConfig()))
    np.testing.assert_allclose(noiseless.shown_levels, noiseless.true_levels, atol=1e-9)
    errors = {}
    for scenario in ("leak T1", f"leak T1 + {sensor}"):
        result = simulate(registry.build("mpc"), scenario, NoiseSpec(0.05), plant_seed=3,
                          estimator=LevelEstimator(EstimatorConfig(sensor_noise_sigma=0.05)))
        errors[scenario] = np.abs(result.shown_levels - result.true_levels).mean()
    assert errors[f"leak T1 + {sensor}"] < errors["leak T1"] + 0.05, errors


def test_an_undiagnosed_stuck_sensor_misleads_the_estimate():
    """Told nothing of it, the filter fuses the stuck reading like any other."""
    result = simulate(registry.build("all_open"), "leak T1 + sensor_stuck T4",
                      NoiseSpec(0.02), diagnosed_fault="leak T1",
                      estimator=LevelEstimator(EstimatorConfig(sensor_noise_sigma=0.02)))
    assert np.abs(result.shown_levels - result.true_levels)[-1, 5] > 20
