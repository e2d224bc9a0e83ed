"""Time (model.md, "Time: substeps, control periods and delays"): the plant in substeps of
``plant_dt``, measured every ``control_period``, the applied valves held between
commands, a command applying from the first substep at or after its due time; against the
paper's one step a decision, against hand-made steps, and against the worked values of
model.md (an independent implementation's)."""
import numpy as np
import pytest

from c130_fuel_sim import metrics, model
from c130_fuel_sim.plant import FuelPlant, NoiseSpec, run_trial, substeps_per_period

CLOSED, OPEN = model.ACTIONS[0], model.ACTIONS[63]


def hold(valves):
    return lambda measured, k: valves


def trial(scenario, policy, plant_dt=1.0, control_period=None, noise=NoiseSpec(), seed=0):
    plant = FuelPlant(noise=noise, plant_dt=plant_dt, control_period=control_period,
                      scenario=scenario, seed=seed)
    run = run_trial(plant, policy)
    return plant, run, metrics.trial_metrics(run["true_levels"], plant_dt)


def paper_trial(scenario, policy, noise=NoiseSpec(), seed=0):
    """The paper's model, step by step by hand: model.step once a decision."""
    levels, states, rng = model.initial_levels(), [], np.random.default_rng(seed)
    scenario = model.parse(scenario)
    k = 0
    while True:
        states.append(levels)
        if model.is_terminal(levels, scenario.effects(k)):
            return np.array(states)
        reading = levels * rng.normal(1.0, noise.sigma, 6) if noise.sigma and \
            noise.mode == "sensor" else levels.copy()
        nxt = model.step(levels, policy(scenario.measure(reading, k, {}), k),
                         scenario.effects(k), 1.0)
        if noise.mode == "process" and noise.sigma:
            nxt = np.maximum(nxt * rng.normal(1.0, noise.sigma, 6), 0.0)
        levels, k = nxt, k + 1


@pytest.mark.parametrize("scenario", ["leak T2", "pump_failure T1 + leak T4 onset=3",
                                      "valve_degraded V2 + leak T1", "sensor_bias T3 onset=4"])
@pytest.mark.parametrize("noise", [NoiseSpec(), NoiseSpec(0.05), NoiseSpec(0.05, "process")])
def test_substeps_at_plant_dt_1_are_the_papers_steps_bit_for_bit(scenario, noise):
    def policy(measured, k):
        return model.ACTIONS[(k * 7 + int(measured[0])) % 64]
    _, run, _ = trial(scenario, policy, noise=noise, seed=3)
    np.testing.assert_array_equal(run["true_levels"], paper_trial(scenario, policy, noise, 3))


def test_a_control_period_holds_the_valves_for_its_substeps():
    plant = FuelPlant(plant_dt=0.25, control_period=1.0, scenario=model.parse("leak T2"))
    plant.step(OPEN)
    expected, levels = [model.initial_levels()], model.initial_levels()
    for _ in range(4):
        levels = model.step(levels, OPEN, model.parse("leak T2").effects(0), 0.25)
        expected.append(levels)
    np.testing.assert_array_equal(np.array(plant.series), np.array(expected))
    assert (plant.step_index, plant.substep, plant.time) == (1, 4, 1.0)
    # the look-ahead of a controller predicts the same period with one call
    np.testing.assert_array_equal(model.period(model.initial_levels(), OPEN,
                                               model.parse("leak T2").effects(0), 0.25, 4),
                                  plant.levels)


def test_a_period_must_be_a_whole_multiple_of_plant_dt():
    assert substeps_per_period(0.1, 0.3) == 3
    with pytest.raises(ValueError, match="control_period 0.35 is not a whole multiple of "
                       "plant_dt 0.1"):
        substeps_per_period(0.1, 0.35)
    with pytest.raises(ValueError, match="process noise .* the paper's period only"):
        FuelPlant(noise=NoiseSpec(0.05, "process"), plant_dt=0.5)


@pytest.mark.parametrize("plant_dt", [1.0, 0.25, 0.1])
def test_the_fuel_lost_is_the_engines_draw_plus_the_leaks(plant_dt):
    """Conservation: every substep the tanks lose what the engines drew (both sides' 10 a
    second, as long as there is fuel to draw) and what the leak drained, to 1e-9."""
    scenario = model.parse("leak T2 F=6 + valve_degraded V3 k=0.5")
    plant, run, _ = trial(scenario, hold(OPEN), plant_dt)
    series, effects = run["true_levels"], scenario.effects(0)
    for before, after in zip(series[:-1], series[1:]):
        pumped = model.step(before, OPEN, _no_transfer(effects), plant_dt)  # the pumps alone
        drawn = before.sum() - pumped.sum()
        drained = (pumped * effects[model.DRAIN] * plant_dt).sum()
        assert before.sum() - after.sum() == pytest.approx(drawn + drained, abs=1e-9)


def _no_transfer(effects):
    """The effects with every valve shut and no drain: a step is the engines' draw alone."""
    rows = np.array(effects)
    rows[model.GATE] = rows[model.FORCE] = rows[model.DRAIN] = 0.0
    return rows


def test_halving_plant_dt_about_halves_the_difference_to_a_fine_reference():
    """First-order convergence to the continuous-time model (model.md): the state at a
    fixed time (8 s, before any trial ends: the end time itself is on the grid of
    substeps) from substeps of 0.08, 0.04 and 0.02 against one of 0.0025."""
    def at_eight(plant_dt):
        _, run, _ = trial("leak T2 + valve_degraded V3", hold(OPEN), plant_dt)
        return run["true_levels"][round(8 / plant_dt)]
    reference = at_eight(0.0025)
    errors = [np.abs(at_eight(dt) - reference).max() for dt in (0.08, 0.04, 0.02)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(1.7 < ratio < 2.3 for ratio in ratios), (errors, ratios)


@pytest.mark.parametrize(("plant_dt", "closed_max", "closed_total", "open_max"), [
    (1.0, 152.53, 2448.0, 57.41), (0.1, 151.13, 2408.4, 55.25), (0.01, 151.03, 2404.2, 55.08)])
def test_model_md_worked_values_of_a_leak_held_closed_and_held_open(plant_dt, closed_max,
                                                                     closed_total, open_max):
    closed = trial("leak T2", hold(CLOSED), plant_dt)[2]
    opened = trial("leak T2", hold(OPEN), plant_dt)[2]
    assert round(closed["max_imbalance"], 2) == closed_max
    assert round(closed["total_imbalance"], 1) == closed_total
    assert round(opened["max_imbalance"], 2) == open_max


def test_the_end_test_comes_after_every_substep_so_the_last_period_may_be_short():
    plant, run, found = trial("leak T1 F=4", hold(OPEN), 0.25, 1.0)  # ends at 25.25
    assert model.is_terminal(run["true_levels"][-1])
    assert not model.is_terminal(run["true_levels"][-2])
    assert len(run["true_levels"]) - 1 == plant.substep and plant.substep % 4 != 0
    assert found["duration"] == plant.substep * 0.25 == plant.time


def test_a_delayed_command_applies_from_the_first_substep_at_or_after_its_due_time():
    plant = FuelPlant(plant_dt=0.25, control_period=1.0)
    plant.step(OPEN, delay=0.6)           # due 0.6: from the substep starting at 0.75
    assert [c.applied for c in plant.commands] == [0.75]
    plant.step(CLOSED, delay=1.5)         # due 2.5: in the next period
    assert plant.commands[-1].applied is None and np.all(plant.valves == OPEN)
    plant.step(OPEN, delay=0.0)           # due 2.0, but after the one before it: 2.5
    assert [c.applied for c in plant.commands] == [0.75, 2.5, 2.5]
    expected, levels = [model.initial_levels()], model.initial_levels()
    for i in range(12):
        valves = CLOSED if i < 3 else OPEN
        levels = model.step(levels, valves, model.NOMINAL_EFFECTS, 0.25)
        expected.append(levels)
    # the two commands due at 2.5 apply in order: the last of them holds
    np.testing.assert_array_equal(np.array(plant.series), np.array(expected))
