"""The estimator and the diagnoser in time (model.md, "Time"): each predicts a
measurement from the one before with the plant's substeps and the valves applied in each
(with a command delay they change within a period), knows the faults at times, and the
diagnoser's onsets are times; ``TrialSteps`` pairs each measurement with the valves of
the substeps since the one before, as the plant publishes them."""
import numpy as np
import pytest

from c130_fuel_sim import faults, messages, model, protocol
from c130_fuel_sim.plant import FuelPlant, NoiseSpec
from c130_fuel_sim.trial_account import TrialAccount
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import simulate
from c130_ftc_controllers.diagnoser import Diagnoser, DiagnoserConfig
from c130_ftc_controllers.estimator import EstimatorConfig, LevelEstimator
from c130_ftc_controllers.trial_steps import TrialSteps

CLOSED, OPEN = model.ACTIONS[0], model.ACTIONS[63]


def test_a_period_is_predicted_through_its_substeps_with_the_valves_of_each():
    """Four substeps of 0.25, closed twice then open twice (a command applied half a
    period late): the prediction is model.step four times by hand, and the model error
    over the period is 0.05^2 per time unit times 1; over a period of 0.5, times 0.5.
    With sensor noise 0.01 of levels near 90 (R ~ 0.8) the posterior variance of each
    tank is P R / (P + R), the prior exact."""
    effects = model.parse("leak T2").effects(0)
    by_hand = model.initial_levels()
    for valves in (CLOSED, CLOSED, OPEN, OPEN):
        by_hand = model.step(by_hand, valves, effects, 0.25)
    for window, span in (([CLOSED, CLOSED, OPEN, OPEN], 1.0), ([CLOSED, OPEN], 0.5)):
        estimator = LevelEstimator(EstimatorConfig(dt=0.25, sensor_noise_sigma=0.01,
                                                   outlier_gate=0.0))
        estimator.diagnose(model.parse("leak T2"))
        estimator.estimate(model.initial_levels(), np.zeros((0, 6)), 0)
        expected = by_hand if span == 1.0 else model.step(model.step(
            model.initial_levels(), CLOSED, effects, 0.25), OPEN, effects, 0.25)
        assert np.array_equal(estimator.estimate(expected, np.array(window), 1), expected)
        assert estimator.substep == len(window)
        prior = 0.05 ** 2 * span
        sensor = 0.01 ** 2 * (expected ** 2 + prior)
        np.testing.assert_allclose(np.diag(estimator.cov), prior * sensor / (prior + sensor),
                                   rtol=1e-9)


@pytest.mark.parametrize(("control_period", "command_delay"), [(1.0, 0.5), (0.5, 0.75)])
@pytest.mark.parametrize("scenario", ["leak T2 onset=2.25 + sensor_stuck T4 onset=1.5",
                                      "pump_failure T1 onset=1.75 + leak T3", "none"])
def test_with_substeps_and_a_delay_a_noiseless_measurement_is_predicted_exactly(
        control_period, command_delay, scenario):
    """The random controller changes the valves every period, and with the delay they
    change within one; onsets fall within periods (at 2.25: from the substep that starts
    there). The filter assumes sensor noise (a gain well below 1), so its estimate is the
    plant's state only if its prediction is, to the last bit."""
    run = simulate(registry.build("random"), scenario, dt=0.25, control_period=control_period,
                   command_delay=command_delay,
                   estimator=LevelEstimator(EstimatorConfig(dt=0.25, sensor_noise_sigma=0.05,
                                                            outlier_gate=0.0)))
    per = round(control_period / 0.25)
    measured_at = [*range(0, len(run.valves), per), len(run.valves)]
    assert len(run.shown_levels) == len(measured_at) == len(run.decisions) + 1
    assert any(np.any(run.valves[k:k + per] != run.valves[k]) for k in measured_at[:-1])
    np.testing.assert_array_equal(run.shown_levels, run.true_levels[measured_at])


def diagnose(scenario, dt=1.0, control_period=None, command_delay=0.0, sigma=0.0, seed=0):
    """The diagnoser's announcements (decided step, scenario) over a trial whose valves
    change every period, handed the valves of each substep as the harness hands them."""
    plant = FuelPlant(NoiseSpec(sigma), plant_dt=dt, control_period=control_period,
                      scenario=faults.parse(scenario), seed=seed)
    core = Diagnoser(DiagnoserConfig(dt=dt, sensor_noise_sigma=sigma))
    said, before = [], 0
    while True:
        valves = np.array(plant.valve_series[before:plant.substep]).reshape(-1, 6)
        before = plant.substep
        told = core.observe(plant.measure(), valves, plant.step_index)
        if told.changed:
            said.append((told.decided_step, told.scenario))
        if plant.done:
            return said
        plant.step(model.ACTIONS[(plant.step_index * 37 + 5) % 64], command_delay)


@pytest.mark.parametrize("sigma", [0.0, 0.02])
@pytest.mark.parametrize("scenario", ["none", "leak T1", "leak TRA F=16", "leak T4 onset=3"])
def test_with_substeps_and_a_delay_the_diagnoser_isolates_a_leak_as_at_the_papers_timing(
        scenario, sigma):
    """At a period of 1 in substeps of 0.25, each command half a period late: the same
    announcements at the same steps as at the paper's one step a period (the valves held
    from a period's last substep instead name a degraded valve in the fault-free trial
    at step 1 and a cascade of faults after it)."""
    papers = diagnose(scenario, sigma=sigma)
    assert papers == diagnose(scenario, 0.25, 1.0, 0.5, sigma)
    assert [str(s) for _, s in papers] == ([] if scenario == "none" else [scenario])


@pytest.mark.parametrize(("scenario", "decided", "said"), [
    # visible first at the measurement of 3.5 (step 7): the period into it starts at 3.0
    ("leak T3 F=4 onset=3", 7, "leak T3 F=4 onset=3"),
    # stuck at 2.0 (step 4), told apart by the next reading, at 2.5
    ("sensor_stuck T4 onset=2", 5, "sensor_stuck T4 onset=2"),
    # the reading at 1.5 (step 3) jumps, the one at 2.0 confirms the bias
    ("sensor_bias T3 onset=1.5", 4, "sensor_bias T3 b=9.99999503686422 onset=1.5"),
    # from 0, but hidden while the tanks before T2 in its pump order feed its side: the
    # measurements first differ from a healthy plant's at 15.5 (step 31), in the period
    # from 15
    ("pump_failure T2", 31, "pump_failure T2 onset=15"),
])
def test_the_diagnosers_onsets_are_times(scenario, decided, said):
    """At a period of 0.5 (substeps of 0.25, each command 0.75 late, noiseless): each
    fault announced at the first measurement that differs from a healthy plant's (found
    by hand, as ``isolability`` does), with the time it applies from, the step it was
    decided at counted in periods."""
    assert [(k, str(s)) for k, s in diagnose(scenario, 0.25, 0.5, 0.75)] == [(decided, said)]


def _valves(ns: int, frame: str, valves) -> messages.JointState:
    return messages.channels(ns, model.VALVES, valves, frame)


def test_each_measurement_is_paired_with_the_valves_of_the_substeps_since_the_one_before():
    """A trial of substeps 0.25 measured every 1 that ends at 1.5: the plant stamps each
    substep's applied valves at its end (and zeros at the start); the measurement at 1.0
    gets those stamped 0.25 to 1.0, the final one at 1.5 those of 1.25 and 1.5 (its
    period is short: step 2), the first none. Topics in any order: a measurement waits
    for the valves of its own stamp."""
    start = 5_000_000_000
    account = TrialAccount("run", 3, 7, model.NO_FAULT, 9, NoiseSpec(), "lockstep", 0.25, 1.0)
    steps = TrialSteps()
    event = account.started(start)
    assert steps.start(protocol.find_status(event, protocol.TRIAL_STATUS), start)
    frame = protocol.trial_frame(3, "run", start)
    ns = [start + round(i * 0.25e9) for i in range(7)]
    for i in (0, 4, 6):
        steps.add_measurement(messages.channels(ns[i], model.TANKS, [100.0 - i] * 6, frame))
    applied = [np.zeros(6)] + [model.ACTIONS[i] for i in range(1, 7)]
    for i in range(4):
        steps.add_valves(_valves(ns[i], frame, applied[i]))
    first = list(steps.ready())
    assert [(r.step, r.valves.shape) for r in first] == [(0, (0, 6))]
    for i in range(4, 7):
        steps.add_valves(_valves(ns[i], frame, applied[i]))
    later = list(steps.ready())
    assert [r.step for r in later] == [1, 2]
    np.testing.assert_array_equal(later[0].valves, applied[1:5])
    np.testing.assert_array_equal(later[1].valves, applied[5:7])
    np.testing.assert_array_equal(later[1].measured, [94.0] * 6)
    with pytest.raises(ValueError, match="expected channels"):
        steps.add_measurement(messages.channels(ns[6], model.VALVES, [1.0] * 6, frame))
