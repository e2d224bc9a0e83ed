"""The prognoser's core: without noise, told the truth, a twin of the running controller
predicts every trial's own end and stranded fuel from every measurement."""
import numpy as np
import pytest

from c130_fuel_sim import faults, metrics, parameters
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
        "leak T1", "leak TRA onset=6", "pump_failure T4 + leak T2 onset=3")),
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
