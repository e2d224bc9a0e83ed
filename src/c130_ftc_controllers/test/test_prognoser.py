"""The prognoser's core: without noise, told the truth, a twin of the running controller
predicts every trial's own end and stranded fuel from every measurement."""
import copy

import numpy as np
import pytest

from c130_fuel_sim import faults, metrics, parameters, prognostics
from c130_fuel_sim.plant import NoiseSpec
from c130_fuel_sim.scenarios import diagnosed
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import simulate
from c130_ftc_controllers.prognoser import (
    PROGNOSER,
    Prognoser,
    PrognoserConfig,
    follow_run,
    told_at_each_step,
)


def prognoses(controller, scenario, sigma=0.0, seed=3, period=1.0, delay=0.0):
    """A trial of ``controller`` told the truth, and the prognoses of each measurement."""
    scenario = faults.parse(scenario)
    built = registry.build(controller, seed=seed, noise_sigma=sigma)
    run = simulate(built, scenario, NoiseSpec(sigma), 10 + seed, seed,
                   control_period=period, command_delay=delay)
    values = parameters.resolve(PROGNOSER, {
        "controller": controller, "controller_parameters": f"{{seed: {seed}, "
        f"noise_sigma: {sigma}}}", "noise_sigma": sigma})
    core = Prognoser(PrognoserConfig.from_values(values))
    return run, follow_run(core, run, told_at_each_step(run, diagnosed(scenario, -1)),
                           10 + seed, delay)


# Not ``random`` (the draws it will make are not the prognoser's to know), and a learner
# only where what it is told holds from the start: it learns again when a diagnosed fault
# sets in, which a forward simulation does not foresee (its policy is the one it has).
@pytest.mark.parametrize("controller,scenario", [
    *((c, s) for c in ("mpc", "all_open") for s in (
        "leak T1", "leak TRA onset=6", "pump_failure T4 + leak T2 onset=3",
        # faults that grow: the forward simulation grows them as the plant does
        "leak T2 ramp=10", "pump_degraded T1 c=0 onset=4 ramp=10",
        "valve_degraded V1 k=0.2 ramp=8 + leak T3 F=16 ramp=5")),
    ("neural_rl", "leak T2 ramp=10"), ("neural_rl", "pump_degraded T1 c=0 onset=4 ramp=10"),
    *((c, s) for c in ("online_rl", "offline_rl") for s in (
        "leak T1", "pump_failure T4 + leak T2"))])
def test_without_noise_every_prognosis_is_the_trials_own_end(controller, scenario):
    run, found = prognoses(controller, scenario)
    end = (len(run.valves)) * run.plant_dt
    assert len(found) == len(run.shown_levels)
    assert [p.end_time for p in found] == [end] * len(found)
    assert [p.stranded_fuel for p in found] == \
        pytest.approx([metrics.stranded_fuel(run.true_levels)] * len(found), abs=1e-9)
    assert all(p.end_time_std == 0 and p.stranded_fuel_std == 0 for p in found)


def test_a_command_delay_and_a_longer_period_are_foreseen():
    run, found = prognoses("mpc", "leak T2", period=2.0, delay=1.0)
    end = (len(run.valves)) * run.plant_dt
    assert [p.end_time for p in found] == [end] * len(found)


def test_the_threshold_crossing_is_the_diagnosed_faults():
    _, found = prognoses("mpc", "pump_failure T4 onset=5 + leak T2 F=16")
    assert {p.threshold_time for p in found} == {5.0}
    # a fault that grows crosses where prognostics says (model.md's worked values: a pump
    # failing over 10 from 4 at 9, a leak F=8 over 10 at 10), from every measurement
    for scenario, crossing in (("pump_degraded T1 c=0 onset=4 ramp=10", 9.0),
                               ("leak T2 ramp=10", 10.0)):
        run, found = prognoses("mpc", scenario)
        end = len(run.valves) * run.plant_dt
        assert crossing == prognostics.crossing_time(faults.parse(scenario), end, 1.0, 1.0)
        assert {p.threshold_time for p in found} == {crossing}
        assert all(p.threshold_time_std == 0 for p in found)
    # a leak of F = 16 drains less than the paper's 1/8: alone, it crosses nothing
    assert all(np.isnan(p.threshold_time) for p in prognoses("mpc", "leak T2 F=16")[1])


def test_with_noise_the_ensemble_has_a_spread_and_stays_near_the_end():
    run, found = prognoses("mpc", "leak T2", sigma=0.02)
    end = (len(run.valves)) * run.plant_dt
    assert any(p.end_time_std > 0 for p in found)
    assert np.mean([abs(p.end_time - end) for p in found]) < 1.0


def test_the_prognoser_refuses_a_controller_it_cannot_build_naming_the_parameter():
    values = parameters.resolve(PROGNOSER, {"controller": "nosuch"})
    with pytest.raises(parameters.ParameterError, match="parameter 'controller'"):
        PrognoserConfig.from_values(values)
    values = parameters.resolve(PROGNOSER, {"controller_parameters": "{horizon: 0}"})
    with pytest.raises(parameters.ParameterError, match="parameter 'controller_parameters'"):
        PrognoserConfig.from_values(values)


@pytest.mark.parametrize("controller,params", [
    ("mpc", {}), ("mpc", {"horizon": 2}), ("mpc", {"density": 0.5}), ("offline_rl", {}),
    ("online_rl", {}), ("neural_rl", {}), ("all_open", {}), ("none", {})])
def test_a_batched_policy_is_each_states_own_decision(controller, params):
    """``Controller.policy`` answers a batch of states as the controller's own ``act``
    would answer each (a copy of it, so nothing is learnt between them), and leaves the
    controller as it was. MPC with sampled actions draws them from the rng it is given:
    the same draws give the same actions."""
    built = registry.build(controller, seed=1, **params)
    built.reset(4)
    built.diagnose(faults.parse("leak T2 onset=2"))
    built.act(np.full(6, 90.0), 0)
    states = np.array([[80, 70, 90, 85, 60, 75], [50, 55, 40, 60, 45, 58],
                       [20, 30, 25, 10, 15, 35]], dtype=float)
    before = copy.deepcopy(built.__dict__.get("weights"))
    actions = built.policy(states, 3, np.random.default_rng(7))
    if before is not None:
        np.testing.assert_array_equal(built.weights, before)
    for state, action in zip(states, actions):
        twin = copy.deepcopy(built)
        twin.predict = twin.prediction_model(twin.known_fault(3), np.random.default_rng(7))
        if "density" in params:  # a batch draws its samples at once: compare one alone
            action = built.policy(state[None, :], 3, np.random.default_rng(7))[0]
            twin.rng = np.random.default_rng(7)
        assert twin.act(state, 3).action == action
