"""Control under wear: model.md's worked values of "Wear" (noiseless, every tank at 100,
onset 0, one-step MPC told the scenario, at plant_dt 1), the degenerate faults of wear
trial for trial, a controller's prediction of a fault that grows (one period and deeper),
the estimator told a fault that grows, and what the sensors can tell of them (the
isolability table)."""
import numpy as np
import pytest

from c130_fuel_sim import faults, metrics, model, ties
from c130_fuel_sim.plant import FuelPlant, NoiseSpec, run_trial
from c130_ftc_controllers import isolability
from c130_ftc_controllers.closed_loop import simulate
from c130_ftc_controllers.controller import NoControl
from c130_ftc_controllers.estimator import LevelEstimator
from c130_ftc_controllers.mpc import MpcConfig, MpcController, plan
from c130_ftc_controllers.prediction import PredictionModel


def outcome(controller, scenario):
    run = simulate(controller, scenario)
    found = metrics.trial_metrics(run.true_levels)
    return (found["duration"], round(found["max_imbalance"], 2),
            round(found["stranded_fuel"], 2))


@pytest.mark.parametrize("scenario, mpc, closed", [
    # a pump at a quarter of its capacity: MPC keeps the aircraft all but level
    ("pump_degraded T1 c=0.25", (30.0, 1.92, 0.0), (30.0, 50.0, 0.0)),
    # a leak that grows over ten time units is caught while it is small
    ("leak T2 ramp=10", (26.0, 0.94, 2.93), (27.0, 112.7, 3.65)),
    ("leak T2", (25.0, 24.06, 0.0), (26.0, 152.53, 3.74)),
    # a pump that fails over ten time units strands half a failed pump's fuel
    ("pump_degraded T1 c=0 ramp=10", (30.0, 20.82, 10.1), (29.0, 60.0, 20.0)),
    ("pump_failure T1", (29.0, 39.39, 20.0), (25.0, 300.0, 100.0)),
])
def test_the_worked_values_of_wear(scenario, mpc, closed):
    assert outcome(MpcController(), scenario) == mpc
    assert outcome(NoControl(), scenario) == closed


def trials(scenario, noise, seeds=range(3)):
    return [simulate(MpcController(), scenario, noise, plant_seed=seed) for seed in seeds]


@pytest.mark.parametrize("noise", [NoiseSpec(), NoiseSpec(0.05)])
@pytest.mark.parametrize("degenerate, same", [
    ("pump_degraded T1 c=1", "none"),
    ("pump_degraded T3 c=1 + leak T2", "leak T2"),
    ("pump_degraded T1 c=0", "pump_failure T1"),
    ("pump_degraded T4 c=0 onset=3 + leak T1", "pump_failure T4 onset=3 + leak T1"),
    ("leak T2 ramp=0", "leak T2"),
])
def test_a_degenerate_fault_of_wear_is_its_twin_trial_for_trial(degenerate, same, noise):
    for ours, twin in zip(trials(degenerate, noise), trials(same, noise)):
        np.testing.assert_array_equal(ours.true_levels.view(np.uint64),
                                      twin.true_levels.view(np.uint64))
        np.testing.assert_array_equal(ours.measured_levels, twin.measured_levels)
        assert [d.action for d in ours.decisions] == [d.action for d in twin.decisions]


LEAK_GROWING = faults.parse("leak T2 ramp=10")


@pytest.mark.parametrize("dt", [1.0, 0.25])
def test_a_prediction_grows_the_fault_as_the_plant_does(dt):
    """Told at time 2 of a leak that grows until 10, the model predicts each period
    ahead, from the plant's own state at its start, to the plant's state at its end, bit
    for bit; the fault held at its size at the decision misses it."""
    valves = model.ACTIONS[37]
    substeps = round(1.0 / dt)
    true = run_trial(FuelPlant(plant_dt=dt, scenario=LEAK_GROWING, control_period=1.0),
                     lambda measured, step: valves, max_steps=5)["true_levels"]
    predict = PredictionModel(LEAK_GROWING.known_at(2.0), dt, substeps=substeps)
    for ahead in (0, 1, 2):
        start = (2 + ahead) * substeps
        np.testing.assert_array_equal(
            predict(true[start], valves, float(ahead)).view(np.uint64),
            true[start + substeps].view(np.uint64))
    held = model.period(true[3 * substeps], valves, predict.effects, dt, substeps)
    assert not np.array_equal(held, true[4 * substeps])


def test_two_step_mpc_decides_on_the_fault_as_grown_at_its_second_step():
    """N = 2 (the paper's lowest D on any path): each first action costs the lowest D of
    its child and its grandchildren, the grandchildren under the leak as it will be one
    period on; brute force by the model's own step, against the search's choice."""
    known = LEAK_GROWING.known_at(1.0)
    now, later = known.effects(0.0), known.effects(1.0)
    rng = np.random.default_rng(3)
    for levels in rng.uniform(20.0, 100.0, (40, 6)):
        children = model.step(levels[None], model.ACTIONS, now)
        grandchildren = model.step(children[:, None], model.ACTIONS[None], later)
        costs = np.minimum(model.imbalance(children), model.imbalance(grandchildren).min(axis=1))
        chosen = plan(levels, PredictionModel(known), MpcConfig(horizon=2),
                      np.random.default_rng(0))
        assert chosen == ties.lowest(costs), levels


@pytest.mark.parametrize("scenario", [
    "sensor_bias T1 b=-10 onset=3 ramp=10", "sensor_bias TRA b=25 ramp=4 + leak T2 ramp=10",
    "pump_degraded T1 c=0 ramp=10 + valve_degraded V1 ramp=5"])
def test_told_a_fault_that_grows_the_estimate_on_a_noiseless_plant_is_the_true_level(
        scenario):
    """The model grows the fault as the plant does, and a drifting sensor's bias is taken
    off as far as it has grown (taken off whole from the onset, T1's estimate of the first
    scenario is 9.0 off at time 4, where the sensor reads 1 low, not 10)."""
    run = simulate(MpcController(), scenario, estimator=LevelEstimator())
    np.testing.assert_allclose(run.shown_levels, run.true_levels, atol=1e-9)


def test_what_the_sensors_can_tell_of_wear():
    """A ramp shows a step later than its abrupt fault (at the onset it is nothing); a pump
    at half capacity still feeds its own engine, so no way of flying shows it; a pump that
    fails over ten time units behind another tank in the pump order has failed before it
    is asked to pump, and reads as the abrupt failure."""
    rows = {row.fault: row for row in isolability.table()}
    assert set(rows["leak T2 ramp=10"].first_step.values()) == {2}
    assert set(rows["leak T2"].first_step.values()) == {1}
    assert set(rows["sensor_bias T1 ramp=10"].first_step.values()) == {1}
    assert set(rows["pump_degraded T1"].first_step.values()) == {None}
    assert rows["pump_degraded T1 c=0.25"].first_step["all closed"] == 1
    for policy, alike in rows["pump_degraded T2 c=0 ramp=10"].confused.items():
        assert alike == ("pump_failure T2",), policy
    assert rows["pump_degraded T1 c=0 ramp=10"].first_step["all closed"] == 7
    summary = {kind: steps for kind, steps, _ in isolability.by_kind(list(rows.values()))}
    assert summary["leak ramp=10"] == {name: "2" for name in isolability.POLICIES}
    assert summary["pump_degraded"] == {name: "never" for name in isolability.POLICIES}
