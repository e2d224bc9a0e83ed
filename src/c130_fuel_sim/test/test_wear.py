"""Wear (model.md, "Wear: faults that grow, and what is left"): degraded pumps and ramps,
each substep against values computed by hand; the degenerate cases bit for bit (c = 1 is
no fault, c = 0 is a pump failure, ramp = 0 the abrupt fault); the faults' health."""
import math

import numpy as np
import pytest

from c130_fuel_sim import faults, model
from c130_fuel_sim.plant import FuelPlant, NoiseSpec, run_trial

FULL = np.full(6, 100.0)
CLOSED = np.zeros(6)


def step(scenario, levels=FULL, commanded=CLOSED, at=0.0, dt=1.0):
    return model.step(levels, commanded, faults.parse(scenario).effects(at), dt)


def random_states(seed=5, count=300):
    """Levels of every size, some tanks near empty and some at 0, so that degraded pumps
    limit a side, cross-feeds happen and pumps run dry."""
    rng = np.random.default_rng(seed)
    levels = rng.uniform(0, 100, (count, 6)) * (rng.random((count, 6)) < 0.7)
    return levels * np.where(rng.random((count, 1)) < 0.5, 0.1, 1.0)


def bits(array):
    return np.asarray(array, dtype=float).view(np.uint64)


# --- a degraded pump, one substep by hand ----------------------------------------------------

def test_a_degraded_pump_delivers_at_most_its_share_of_both_engines_demand():
    # c = 0.25: T1 delivers at most 0.25 * 20 = 5, so T2 gives the left's other 5
    np.testing.assert_array_equal(step("pump_degraded T1 c=0.25"), [95, 95, 100, 100, 100, 90])
    # at half capacity a pump still feeds its own engine alone (10 = E)
    np.testing.assert_array_equal(step("pump_degraded T1"), step("none"))


def test_a_side_whose_pumps_cannot_deliver_its_demand_is_covered_by_the_other():
    # c = 0.1 on T1: left deliverable = min(50, 2) + 2 + 3 = 7 < 10; the left gives its
    # 7 in pump order, the right covers the deficit 20 - 7 = 13 from T4
    np.testing.assert_array_equal(step("pump_degraded T1 c=0.1", [50, 2, 3, 50, 50, 50]),
                                  [48, 0, 0, 50, 50, 37])
    # a cross-feed asks up to 2E of a tank: a half-capacity pump gives only 10 of it
    # (right: T4 at 0, T3 at 0, TRA 2: the left covers 18 of the right's deficit)
    np.testing.assert_array_equal(step("pump_degraded T1", [50, 50, 50, 2, 0, 0]),
                                  [40, 42, 50, 0, 0, 0])
    np.testing.assert_array_equal(step("none", [50, 50, 50, 2, 0, 0]), [32, 50, 50, 0, 0, 0])


def test_a_degraded_pump_at_full_capacity_is_no_fault_bit_for_bit():
    levels = random_states()
    for dt in (1.0, 0.25):
        for action in model.ACTIONS[::5]:
            np.testing.assert_array_equal(
                bits(step("pump_degraded T1 c=1 + pump_degraded T3 c=1", levels, action,
                          dt=dt)), bits(model.step(levels, action, dt=dt)))


@pytest.mark.parametrize("degraded, failed", [
    ("pump_degraded T1 c=0", "pump_failure T1"),
    ("pump_degraded TLA c=0 + leak TLA", "pump_failure TLA + leak TLA"),
    ("pump_degraded T2 c=0 + pump_degraded T4 c=0", "pump_failure T2 + pump_failure T4"),
])
def test_a_degraded_pump_at_no_capacity_is_a_pump_failure_bit_for_bit(degraded, failed):
    levels = random_states(6)
    for action in model.ACTIONS[::3]:
        np.testing.assert_array_equal(bits(step(degraded, levels, action)),
                                      bits(step(failed, levels, action)))
    np.testing.assert_array_equal(model.is_terminal(levels, faults.parse(degraded).effects()),
                                  model.is_terminal(levels, faults.parse(failed).effects()))


def test_a_degraded_pumps_tank_still_counts_for_the_end_of_a_trial():
    """A pump with any capacity left is working: its tank's fuel can still feed an engine;
    at c = 0 it is a failed pump's, stranded."""
    levels = [50, 0, 0, 2, 2, 0.5]
    assert not model.is_terminal(levels, faults.parse("pump_degraded T1 c=0.01").effects())
    assert model.is_terminal(levels, faults.parse("pump_degraded T1 c=0").effects())


# --- ramps -----------------------------------------------------------------------------------

def test_a_ramp_grows_each_magnitude_linearly_from_its_onset():
    """phi(t) = min(1, (t - onset) / T) at a substep's start: a leak drains phi / F, a
    pump's capacity is 1 - phi (1 - c), a valve's coefficient 1 - phi (1 - k)."""
    leak = faults.parse("leak T2 onset=2 ramp=10")
    assert [leak.effects(t)[faults.DRAIN, 1] for t in (0, 2, 3, 7, 12, 20)] == \
        [0.0, 0.0, 0.1 / 8, 0.5 / 8, 1 / 8, 1 / 8]
    pump = faults.parse("pump_degraded T1 c=0 ramp=10")
    assert [pump.effects(t)[faults.PUMP, 0] for t in (0, 3, 10)] == [1.0, 1 - 0.3, 0.0]
    valve = faults.parse("valve_degraded V1 ramp=4")   # k = 0.25
    assert [valve.effects(t)[faults.FLOW, 0] for t in (0, 1, 2, 4)] == \
        [1.0, 1 - 0.25 * 0.75, 1 - 0.5 * 0.75, 0.25]


def test_a_growing_leak_drains_its_share_of_the_substep():
    # at time 4 of a ten-unit ramp phi = 0.4: T2 (not pumped) loses 0.4 * 100 / 8 = 5
    np.testing.assert_array_equal(step("leak T2 ramp=10", at=4.0), [90, 95, 100, 100, 100, 90])


def test_a_drifting_sensor_reads_its_share_of_the_bias_from_its_onset():
    drift = faults.parse("sensor_bias T1 onset=2 ramp=5")   # b = 10
    reading = np.full(6, 50.0)
    assert [drift.measure(reading, t, {})[0] for t in (0, 2, 3, 4.5, 7, 9)] == \
        [50.0, 50.0, 52.0, 55.0, 60.0, 60.0]
    cut = faults.parse("sensor_bias T1 b=-100 ramp=2").measure(reading, 1.0, {})
    assert cut[0] == 0.0                            # never below 0, as the abrupt bias


def test_a_grown_fault_is_the_abrupt_fault_bit_for_bit():
    for kind in ("leak T2 F=3", "valve_degraded V1 k=0.1", "pump_degraded T1 c=0.3"):
        abrupt, grown = faults.parse(kind), faults.parse(f"{kind} onset=1 ramp=0.7")
        for t in (1.7, 2.0, 9.0):
            assert bits(grown.effects(t)).tolist() == bits(abrupt.effects(t)).tolist(), kind
    bias = faults.parse("sensor_bias T3 b=-0.3 ramp=0.7")
    reading = np.array([10.0, 20, 30, 40, 50, 60])
    assert bits(bias.measure(reading, 0.7, {})).tolist() == \
        bits(faults.parse("sensor_bias T3 b=-0.3").measure(reading, 0.7, {})).tolist()


def test_ramp_zero_is_the_abrupt_fault():
    for text in ("leak T2", "pump_degraded T1 c=0.2 onset=3", "valve_degraded V4",
                 "sensor_bias T1 b=-4"):
        assert faults.parse(f"{text} ramp=0") == faults.parse(text)
        assert str(faults.parse(f"{text} ramp=0")) == text


def test_the_plant_grows_a_fault_at_the_start_of_every_substep():
    """At plant_dt 0.5 a two-unit ramp's substeps start at 0, 0.5, 1 and 1.5: phi 0, 0.25,
    0.5, 0.75, then 1; the plant's substeps are the model's under those effects."""
    scenario = faults.parse("leak T2 ramp=2 + pump_degraded T4 c=0 onset=1 ramp=1")
    plant = FuelPlant(plant_dt=0.5, control_period=1.0, scenario=scenario)
    run = run_trial(plant, lambda measured, k: model.ACTIONS[(11 * k) % 64])
    levels = run["true_levels"]
    for i in range(len(levels) - 1):
        effects = scenario.effects(0.5 * i)
        np.testing.assert_array_equal(levels[i + 1], model.step(levels[i], run["valves"][i],
                                                                effects, 0.5))
    assert [scenario.effects(0.5 * i)[faults.DRAIN, 1] * 8 for i in range(5)] == \
        [0.0, 0.25, 0.5, 0.75, 1.0]
    assert [scenario.effects(0.5 * i)[faults.PUMP, 5] for i in range(2, 5)] == [1.0, 0.5, 0.0]


def test_a_look_ahead_knows_a_growing_fault_as_it_is_now():
    """known_at(t): a fault still growing keeps growing, its effects at 0 are those of t;
    a grown one is the abrupt fault from now on."""
    truth = faults.parse("leak T2 onset=2 ramp=10 + valve_stuck_open V1")
    known = truth.known_at(6.0)
    np.testing.assert_array_equal(known.effects(0.0), truth.effects(6.0))
    np.testing.assert_array_equal(known.effects(1.0), truth.effects(7.0))
    assert known.known_at(0.0) == known
    assert str(truth.known_at(12.0)) == "leak T2 + valve_stuck_open V1"
    assert str(truth.known_at(1.0)) == "valve_stuck_open V1"


# --- the written form ------------------------------------------------------------------------

@pytest.mark.parametrize("text, canonical", [
    ("pump_degraded T1 c=0.5", "pump_degraded T1"),
    ("pump_degraded T2 c=0", "pump_degraded T2 c=0"),
    ("leak T2 ramp=10.0 onset=5", "leak T2 onset=5 ramp=10"),
    ("sensor_bias T3 b=-2 ramp=2.5", "sensor_bias T3 b=-2 ramp=2.5"),
    ("valve_degraded V1 ramp=3 + pump_degraded T1 c=0 ramp=10 + pump_failure T4",
     "pump_failure T4 + pump_degraded T1 c=0 ramp=10 + valve_degraded V1 ramp=3"),
])
def test_the_canonical_form_of_wear(text, canonical):
    assert str(faults.parse(text)) == canonical
    assert faults.parse(canonical) == faults.parse(text)


@pytest.mark.parametrize("text, problem", [
    ("valve_stuck_closed V1 ramp=5", "valve_stuck_closed has no ramp"),
    ("valve_stuck_open V2 ramp=5", "valve_stuck_open has no ramp"),
    ("sensor_stuck T1 ramp=5", "sensor_stuck has no ramp"),
    ("pump_failure T1 ramp=5", "pump_failure has no ramp"),
    ("leak T1 ramp=-1", "ramp must be a time in [0, 1000000]"),
    ("leak T1 ramp=10 ramp=5", "ramp is given twice"),
    ("pump_degraded T1 c=1.5", "c=1.5 is out of range (c in [0, 1])"),
    ("pump_degraded V1", "pump_degraded takes a tank"),
    ("pump_degraded T1 + pump_failure T1", "two faults on T1's pump"),
])
def test_a_bad_fault_of_wear_is_refused_naming_it(text, problem):
    with pytest.raises(faults.FaultError) as err:
        faults.parse(text)
    message = str(err.value)
    assert message.startswith(f"fault {text!r}: ") and problem in message, message


def test_a_growing_fault_is_not_the_papers_dynamics():
    assert faults.parse("leak T2").paper_dynamics
    assert not faults.parse("leak T2 ramp=5").paper_dynamics
    assert faults.parse("leak T2 ramp=5").grows and not faults.parse("leak T2").grows


# --- health: the ground truth of wear --------------------------------------------------------

def test_health_is_each_faults_effective_magnitude_at_the_time():
    scenario = faults.parse("leak T2 ramp=10 + pump_failure T1 onset=3 + valve_degraded V1 "
                            "k=0.5 ramp=4 + sensor_bias T3 b=-6 ramp=3 + sensor_stuck T4 "
                            "+ valve_stuck_open V2")
    assert scenario.health_channels() == ("leak T2 F", "pump_failure T1 c",
                                          "valve_degraded V1 k", "sensor_bias T3 b")
    assert scenario.health(0.0) == [math.inf, 1.0, 1.0, 0.0]
    assert scenario.health(2.0) == [40.0, 1.0, 0.75, -4.0]
    assert scenario.health(5.0) == [16.0, 0.0, 0.5, -6.0]
    assert scenario.health(10.0) == [8.0, 0.0, 0.5, -6.0]
    assert faults.parse("none").health_channels() == ()
    assert faults.parse("pump_degraded T1 c=0.2 onset=1").health(0.5) == [1.0]
    assert faults.parse("pump_degraded T1 c=0.2 onset=1").health(1.0) == [0.2]


def test_the_plant_reports_its_faults_health_at_each_measurement():
    plant = FuelPlant(noise=NoiseSpec(0.05), plant_dt=0.5, control_period=1.0,
                      scenario=faults.parse("pump_degraded T1 c=0 ramp=10"), seed=2)
    seen = []
    while not plant.done:
        seen.append((plant.time, plant.health()))
        plant.step(CLOSED)
    assert seen[:3] == [(0.0, [1.0]), (1.0, [0.9]), (2.0, [0.8])]
    assert seen[-1][1] == [0.0]
