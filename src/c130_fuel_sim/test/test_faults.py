"""Fault scenarios: the parser and its canonical form, and each kind's step of the model
against values computed by hand from model.md's "Faults beyond leaks"."""
import numpy as np
import pytest

from c130_fuel_sim import faults, metrics, model
from c130_fuel_sim.plant import FuelPlant, NoiseSpec, run_trial

FULL = np.full(6, 100.0)
CLOSED = np.zeros(6)


def valves(*open_names):
    return np.array([1.0 if name in open_names else 0.0 for name in model.VALVES])


def step(scenario, levels=FULL, commanded=CLOSED, at=0):
    return model.step(levels, commanded, faults.parse(scenario).effects(at))


# --- one step of each kind, by hand ----------------------------------------------------------

def test_a_failed_pump_feeds_no_engine_and_the_next_tank_in_order_does():
    # left: T1's pump failed, so T2 (next in the order) gives the 10; the right as always
    np.testing.assert_array_equal(step("pump_failure T1"), [100, 90, 100, 100, 100, 90])


def test_a_side_whose_working_pumps_cannot_supply_gets_the_other_sides_help():
    # left pumpable = T2 + TLA = 5 + 3 = 8 < 10 (T1's 50 cannot be pumped): the left gives
    # its 8, the right covers the deficit, 20 - 8 = 12, from T4
    np.testing.assert_array_equal(step("pump_failure T1", [50, 5, 3, 50, 50, 50]),
                                  [50, 0, 0, 50, 50, 38])


def test_a_failed_pumps_fuel_still_moves_through_the_conduit_and_leaks():
    # T1 is not pumped (100) but leaks 100/8 and gives a quarter of its gap to the mean of
    # the open tanks, P = (100 + 90) / 2 = 95: T1 = 100 - 5/4 - 12.5, T2 = 90 + 5/4
    np.testing.assert_allclose(step("pump_failure T1 + leak T1", commanded=valves("V1", "V2")),
                               [100 - 1.25 - 12.5, 90 + 1.25, 100, 100, 100, 90])


def test_a_valve_stuck_closed_passes_nothing_whatever_is_commanded():
    # V1 and V2 commanded open, V1 stuck: only T2 is open, alone it moves to its own level
    np.testing.assert_array_equal(step("valve_stuck_closed V1", commanded=valves("V1", "V2")),
                                  [90, 100, 100, 100, 100, 90])
    np.testing.assert_array_equal(step("none", commanded=valves("V1", "V2")),
                                  [91.25, 98.75, 100, 100, 100, 90])


def test_a_valve_stuck_open_passes_fuel_when_it_is_commanded_closed():
    # V2 commanded, V4 stuck open: post-pump T2 = 100, T4 = 90, conduit mean 95
    np.testing.assert_array_equal(step("valve_stuck_open V4", commanded=valves("V2")),
                                  [90, 98.75, 100, 100, 100, 91.25])


def test_a_degraded_valve_moves_its_tank_by_the_flow_weighted_mean():
    # k1 = 0.25: p = (0.25 * 90 + 100) / 1.25 = 98; T1 = 90 + 0.25 (98 - 90) / 4 = 90.5;
    # T2 = 100 + (98 - 100) / 4 = 99.5; the conduit makes and loses no fuel
    after = step("valve_degraded V1", commanded=valves("V1", "V2"))
    np.testing.assert_allclose(after, [90.5, 99.5, 100, 100, 100, 90])
    assert after.sum() == pytest.approx(step("none").sum())


def test_a_leak_drains_with_its_own_constant():
    np.testing.assert_array_equal(step("leak T1 F=16"), [90 - 90 / 16, 100, 100, 100, 100, 90])


def test_a_double_fault_applies_both():
    # T1's pump failed: T2 feeds the left (90), and T2 leaks 90 / 8
    np.testing.assert_array_equal(step("pump_failure T1 + leak T2"),
                                  [100, 90 - 90 / 8, 100, 100, 100, 90])


def test_a_fault_changes_the_steps_from_its_onset_state_on():
    scenario = "pump_failure T1 onset=2"
    np.testing.assert_array_equal(step(scenario, at=1), [90, 100, 100, 100, 100, 90])
    np.testing.assert_array_equal(step(scenario, at=2), [100, 90, 100, 100, 100, 90])


def test_no_fault_is_the_papers_model_to_the_bit():
    levels = np.random.default_rng(5).uniform(0, 100, (200, 6))
    for action in model.ACTIONS[::7]:
        np.testing.assert_array_equal(model.step(levels, action),
                                      model.step(levels, action, faults.NOMINAL_EFFECTS))


# --- the trial's end and stranded fuel -------------------------------------------------------

def test_a_trial_ends_when_the_working_pumps_can_draw_no_more():
    pumps = faults.parse("pump_failure T1").effects()
    stranded = [50, 0, 0, 2, 2, 0.5]              # pumpable 4.5, total 54.5
    assert model.is_terminal(stranded, pumps) and not model.is_terminal(stranded)
    assert not model.is_terminal([50, 0, 0, 2, 2, 1.5], pumps)


def test_a_pump_failure_trial_strands_the_failed_tanks_fuel():
    """All closed, T1's pump failed: T1 never changes from 100, and the trial ends when the
    other five tanks hold 5 or less: the stranded fuel is 100 plus what they hold."""
    run = run_trial(FuelPlant(scenario=model.parse("pump_failure T1")), lambda m, k: CLOSED)
    levels = run["true_levels"]
    assert (levels[:, 0] == 100).all()
    assert levels[-1, 1:].sum() <= 5 < levels[-2, 1:].sum()
    assert metrics.stranded_fuel(levels) == pytest.approx(100 + levels[-1, 1:].sum())


# --- sensors ---------------------------------------------------------------------------------

def test_a_biased_sensor_reads_the_bias_more_and_never_below_zero():
    scenario = faults.parse("sensor_bias T3 b=-5 + sensor_bias T1")
    reading = np.array([100, 100, 100, 100, 3.0, 100])
    np.testing.assert_array_equal(scenario.measure(reading, 0, {}),
                                  [110, 100, 100, 100, 0, 100])


def test_a_stuck_sensor_repeats_its_reading_of_the_onset_step_noise_included():
    plant = FuelPlant(noise=NoiseSpec(0.05), scenario=model.parse("sensor_stuck T2 onset=1"),
                      seed=3)
    twin = FuelPlant(noise=NoiseSpec(0.05), seed=3)
    run, free = (run_trial(p, lambda m, k: CLOSED) for p in (plant, twin))
    stuck, honest = run["measured_levels"], free["measured_levels"]
    assert stuck[0, 1] == honest[0, 1]                       # before the onset: honest
    assert (stuck[1:, 1] == honest[1, 1]).all()              # the onset's reading, held
    np.testing.assert_array_equal(np.delete(stuck, 1, axis=1), np.delete(honest, 1, axis=1))


def test_a_sensor_fault_leaves_the_true_state_alone():
    actions = model.ACTIONS[np.random.default_rng(2).integers(0, 64, 40)]
    runs = [run_trial(FuelPlant(noise=NoiseSpec(0.05), scenario=model.parse(s), seed=8),
                      lambda m, k: actions[k])
            for s in ("leak T2", "leak T2 + sensor_bias T1 b=30 + sensor_stuck T4")]
    np.testing.assert_array_equal(runs[0]["true_levels"], runs[1]["true_levels"])
    assert not np.array_equal(runs[0]["measured_levels"], runs[1]["measured_levels"])


# --- the written form ------------------------------------------------------------------------

@pytest.mark.parametrize("text, canonical", [
    ("none", "none"), (0, "none"), ("0", "none"), (2, "leak T2"), ("6", "leak T4"),
    ("leak T2 F=8", "leak T2"), ("leak T2 F=16.0 onset=5", "leak T2 F=16 onset=5"),
    ("leak T2 onset=5.0", "leak T2 onset=5"), ("leak T2 onset=3.50", "leak T2 onset=3.5"),
    ("valve_stuck_closed V1 + pump_failure T1", "pump_failure T1 + valve_stuck_closed V1"),
    ("  sensor_bias  T3   b=-2.5 +leak T1", "leak T1 + sensor_bias T3 b=-2.5"),
    ("valve_degraded VRA k=0.25 onset=0", "valve_degraded VRA"),
    ("leak T4 + leak T1", "leak T1 + leak T4"),
])
def test_the_canonical_form(text, canonical):
    assert str(faults.parse(text)) == canonical
    assert faults.parse(canonical) == faults.parse(text)


def test_canonical_forms_round_trip_for_every_kind_and_component():
    rng = np.random.default_rng(0)
    for _ in range(300):
        picked, used = [], set()
        for _ in range(rng.integers(1, 4)):
            kind = faults.KINDS[rng.integers(len(faults.KINDS))]
            component = kind.components[rng.integers(6)]
            if (component, kind.part) in used:
                continue
            used.add((component, kind.part))
            words = [kind.name, component]
            if kind.magnitude and rng.random() < 0.5:
                low, high = kind.bounds
                value = rng.uniform(max(low, -90.0) + 0.01, min(high, 90.0) - 0.01)
                words.append(f"{kind.magnitude}={value!r}")
            if rng.random() < 0.5:
                words.append(f"onset={rng.integers(0, 20)}")
            if kind.grows and rng.random() < 0.5:
                words.append(f"ramp={rng.integers(0, 20) / 4}")
            picked.append(" ".join(words))
        scenario = faults.parse(" + ".join(picked))
        assert faults.parse(str(scenario)) == scenario
        assert faults.parse(" + ".join(reversed(picked))) == scenario


@pytest.mark.parametrize("text, problem", [
    ("lek T1", "unknown kind 'lek'; the kinds are leak, pump_failure"),
    ("leak V1", "leak takes a tank (T1 T2 TLA TRA T3 T4), not 'V1'"),
    ("valve_stuck_open T1", "valve_stuck_open takes a valve (V1 V2 VLA VRA V3 V4)"),
    ("leak T1 F=0", "F=0 is out of range (F in [0.1, 1000000])"),
    ("valve_degraded V1 k=1", "k=1 is out of range (0 < k < 1)"),
    ("sensor_bias T1 b=0", "b=0 is out of range (b in [-100, 100], not 0)"),
    ("sensor_bias T1 + sensor_stuck T1", "two faults on T1's sensor (a scenario has at most"),
    ("leak T2 + leak T2 F=4", "two faults on tank T2"),
    ("valve_degraded V1 + valve_stuck_open V1", "two faults on valve V1"),
    ("leak T1 k=0.5", "'k=0.5' is not one of leak's settings (F=VALUE, onset=VALUE, "
                      "ramp=VALUE)"),
    ("leak T1 onset=-1", "onset must be a time in [0, 1000000]"),
    ("leak T1 onset=1e3", "onset must be a time in [0, 1000000]"),
    ("7", "the paper's fault numbers are 0 (none) and 1-6"),
    ("none + leak T1", "'none' stands alone"),
    ("pump_failure", "pump_failure needs a tank"),
])
def test_a_bad_fault_string_is_refused_in_one_line_naming_it(text, problem):
    with pytest.raises(faults.FaultError) as err:
        faults.parse(text)
    message = str(err.value)
    assert message.startswith(f"fault {text!r}: ") and problem in message, message
    assert "\n" not in message


def test_diagnosis_views_of_a_scenario():
    truth = faults.parse("leak T1 F=16 + valve_degraded V3 k=0.5 onset=4 + sensor_stuck T4")
    assert str(truth.nominal()) == "leak T1 + valve_degraded V3 onset=4 + sensor_stuck T4"
    assert str(truth.neighbour()) == \
        "leak T2 F=16 + valve_degraded V4 k=0.5 onset=4 + sensor_stuck T3"
    assert str(truth.delayed(2)) == \
        "leak T1 F=16 onset=2 + valve_degraded V3 k=0.5 onset=6 + sensor_stuck T4 onset=2"
    assert str(truth.known_at(3)) == "leak T1 F=16 + sensor_stuck T4"
    assert str(truth.actuation()) == "leak T1 F=16 + valve_degraded V3 k=0.5 onset=4"
    assert truth.paper_fault == 1 and not truth.paper_dynamics
    assert faults.parse("leak T3 F=4 + sensor_bias T1").paper_dynamics


def test_an_onset_is_a_time_a_substep_starting_at_it_or_after_applies_it():
    """model.md, "Onsets are times": a fault of onset 3.5 changes the substeps that start
    at 3.5 and after (within the time tolerance of a substep computed as i * plant_dt), a
    sensor fault the measurements taken at 3.5 and after; at the paper's period, onset k
    is step k."""
    leak = faults.parse("leak T2 onset=3.5")
    drain = [leak.effects(t)[faults.DRAIN, 1] for t in (0.0, 3.25, 3.5, 0.25 * 14, 3.75)]
    assert drain == [0.0, 0.0, 0.125, 0.125, 0.125]
    late = faults.parse("leak T2 onset=2.1")
    assert 3 * 0.7 < 2.1 and late.effects(3 * 0.7)[faults.DRAIN, 1] == 0.125
    bias = faults.parse("sensor_bias T1 b=10 onset=2.5")
    assert [bias.measure(np.full(6, 50.0), t, {})[0] for t in (2.0, 2.5, 3.0)] == \
        [50.0, 60.0, 60.0]
    assert faults.parse("leak T2 onset=4").effects(4)[faults.DRAIN, 1] == 0.125
    assert faults.parse("leak T2 onset=4").effects(3)[faults.DRAIN, 1] == 0.0
    assert str(leak.known_at(3.5)) == "leak T2" and str(leak.known_at(3.4)) == "none"
