"""The diagnoser against faults that grow (model.md's "Wear"): found while small, their
growth rate estimated, revised when they stop; and what a diagnosis says of them."""
import math

import pytest

from c130_fuel_sim import faults, metrics, model, protocol
from c130_fuel_sim.plant import FuelPlant, NoiseSpec
from c130_ftc_controllers import diagnoser
from c130_ftc_controllers.diagnoser import Diagnoser, DiagnoserConfig

OPEN = model.ACTIONS[-1]


def diagnose(scenario, sigma=0.0, seed=0, growing=True):
    """The diagnoser's announcements (decided step, scenario) over a trial with every
    valve open."""
    plant = FuelPlant(NoiseSpec(sigma), scenario=faults.parse(scenario), seed=seed)
    core = Diagnoser(DiagnoserConfig(sensor_noise_sigma=sigma, growing_faults=growing))
    said = []
    while True:
        told = core.observe(plant.measure(), plant.valves, plant.step_index)
        if told.changed:
            said.append((told.decided_step, told.scenario))
        if plant.done:
            return said
        plant.step(OPEN)


def the_fault(scenario, kind, tank):
    return next((f for f in scenario.faults if (f.kind, f.component) == (kind, tank)), None)


@pytest.mark.parametrize("onset", [0, 4])
@pytest.mark.parametrize("ramp", [5, 10, 20])
@pytest.mark.parametrize("tank", model.TANKS)
def test_noiseless_a_growing_leak_is_found_two_steps_after_its_onset_at_its_rate(
        tank, ramp, onset):
    """A leak F=8 over 5, 10 or 20 grows at 1/40, 1/80, 1/160 a time unit, each on the
    bank's grid: the first substep after its onset drains phi = 1 / ramp of a leak, which
    no abrupt leak of the grid explains as well, and the next confirms it. It is named
    with its rate and its onset, at a fifth of its size or less."""
    truth = faults.parse(f"leak {tank} ramp={ramp} onset={onset}")
    decided, told = diagnose(truth)[0]
    fault = the_fault(told, "leak", tank)
    assert decided == onset + 2 and len(told.faults) == 1, told
    assert faults.growth_rate(fault) == pytest.approx(faults.growth_rate(truth.faults[0]),
                                                      rel=1e-12)
    assert fault.onset == onset
    assert faults.growth(truth.faults[0], decided) <= 0.4


def test_noiseless_a_rate_off_the_grid_is_told_by_its_nearest_rate():
    """A ramp of 15 (1/120 a time unit) lies between the grid's 1/160 and 1/80: the
    nearer, 1/160 (a factor 4/3 against 3/2), is the one named."""
    truth = faults.parse("leak T3 ramp=15")
    _, told = diagnose(truth)[0]
    ratio = faults.growth_rate(the_fault(told, "leak", "T3")) / faults.growth_rate(truth.faults[0])
    assert ratio == pytest.approx(0.75)


def test_noiseless_a_leak_that_stops_growing_is_revised_to_its_full_size():
    """Told as growing to the worst leak the bank tries, it overshoots once the true ramp
    ends at F=8, and the abrupt leak of F=8 takes its place: the magnitude at the end is
    the truth's."""
    truth = faults.parse("leak T2 ramp=10")
    said = diagnose(truth)
    assert [f.ramp > 0 for f in said[0][1].faults] == [True]
    last = said[-1][1]
    assert [(f.kind, f.component, f.magnitude, f.ramp) for f in last.faults] == [
        ("leak", "T2", 8.0, 0.0)]
    assert metrics.diagnosis_metrics(truth, said, end=26.0)["magnitude_error"] == 0.0


def test_at_sigma_002_a_growing_leak_is_found_before_half_its_size_mostly_at_its_rate():
    """Ramps of 20 on every tank, five plant seeds (30 trials, measured): a fault is named
    in every trial at 0.25 to 0.4 of the leak's size, the leak's tank in 29 (the other
    first names the valve beside it, then the leak at half its size); the first
    diagnosis of the leak as growing (22 trials) has the true rate in 15, a neighbour of
    the grid 2, 4 or 8 times it in the rest, which the noise fits as well so soon (in
    the others the leak is first a small abrupt one, F=32)."""
    named, rates = 0, []
    for seed in range(5):
        for tank in model.TANKS:
            truth = faults.parse(f"leak {tank} ramp=20")
            said = diagnose(truth, 0.02, seed)
            assert faults.growth(truth.faults[0], said[0][0]) < 0.5, (tank, seed, said[0])
            right = [(k, the_fault(s, "leak", tank)) for k, s in said
                     if the_fault(s, "leak", tank)]
            named += faults.growth(truth.faults[0], right[0][0]) < 0.5
            grows = [f for _, f in right if f.ramp]
            if grows:
                rates.append(faults.growth_rate(grows[0]) / faults.growth_rate(truth.faults[0]))
    assert named >= 29
    assert all(any(r == pytest.approx(x) for x in (1.0, 2.0, 4.0, 8.0)) for r in rates), rates
    assert sum(r == pytest.approx(1.0) for r in rates) >= 0.6 * len(rates), rates


@pytest.mark.parametrize("scenario", ["leak T1", "leak TRA F=4", "pump_failure T2",
                                      "sensor_bias T4 b=10 onset=4", "none"])
def test_noiseless_an_abrupt_fault_is_told_as_without_the_faults_that_grow(scenario):
    assert diagnose(scenario) == diagnose(scenario, growing=False)


def test_a_growing_fault_is_written_growing_to_the_worst_the_bank_tries_at_its_rate():
    fault = diagnoser.growing("leak", "T2", 0.0125)
    assert (fault.magnitude, fault.ramp) == (2.0, 40.0)  # 1/2 over 40 time units
    pump = diagnoser.growing("pump_degraded", "T1", 0.1)
    assert (pump.magnitude, pump.ramp, faults.growth_rate(pump)) == (0.0, 10.0, 0.1)


def test_the_diagnosis_announces_each_growing_fault_s_rate_and_reads_it_back():
    told = faults.parse("leak T2 F=2 onset=1 ramp=40 + pump_degraded T1 c=0 onset=3 ramp=10"
                        " + sensor_stuck T4 onset=2")
    msg = protocol.diagnosis_announcement(5, told, 7, {"decided_step": 4})
    values = protocol.find_status(msg, protocol.DIAGNOSIS_STATUS)
    assert values["growth_rates"] == "tank T2:0.0125; T1's pump:0.1"
    assert protocol.parse_diagnosis(msg) == (told, 7)
    assert protocol.growth_rates(values) == {"T1's pump": 0.1, "tank T2": 0.0125}
    abrupt = protocol.diagnosis_announcement(5, faults.parse("leak T2"), 7)
    values = protocol.find_status(abrupt, protocol.DIAGNOSIS_STATUS)
    assert "growth_rates" not in values and protocol.growth_rates(values) == {}
    with pytest.raises(ValueError, match="growth rate"):
        protocol.growth_rates({"growth_rates": "0.1"})


def test_growth_metrics_by_hand():
    """A leak F=8 over 10 from onset 2, found at step 4 growing to F=2 over 40 from 2, then
    at step 9 as F=16 from 8; the trial ends at time 20. Found at phi(4) = 2/10; at the end
    the truth is whole (F=8) and the last diagnosis abrupt (F=16): |16 - 8| / 8 = 1. Had
    the growing diagnosis stayed, at 20 it has grown 18/40 of the way: F = 2 / (18/40) =
    4.444..., an error of |4.444 - 8| / 8 = 0.4444."""
    truth = faults.parse("leak T2 onset=2 ramp=10")
    growing = faults.parse("leak T2 F=2 onset=2 ramp=40")
    told = [(-1, faults.NO_FAULT), (4, growing), (9, faults.parse("leak T2 F=16 onset=8"))]
    found = metrics.diagnosis_metrics(truth, told, end=20.0)
    assert found["detection_fraction"] == pytest.approx(0.2)
    assert found["magnitude_error"] == 1.0
    stayed = metrics.diagnosis_metrics(truth, told[:2], end=20.0)
    assert stayed["magnitude_error"] == pytest.approx(abs(2 / (18 / 40) - 8) / 8)
    assert math.isclose(stayed["magnitude_error"], 4 / 9)
    # without the end, the full sizes: F=2 against F=8
    assert metrics.diagnosis_metrics(truth, told[:2])["magnitude_error"] == 0.75
    # a pump that fails over 10 from 0, found at step 7: phi 0.7; a false alarm's phi is 0
    pump = faults.parse("pump_degraded T1 c=0 ramp=10")
    assert metrics.diagnosis_metrics(pump, [(7, faults.parse("pump_failure T1 onset=6"))])[
        "detection_fraction"] == pytest.approx(0.7)
    late = faults.parse("leak T2 onset=5 ramp=10")
    assert metrics.diagnosis_metrics(late, [(3, growing)])["detection_fraction"] == 0.0


@pytest.mark.parametrize("truth, told, isolated, error", [
    ("pump_degraded T1 c=0 ramp=10", "pump_failure T1 onset=6", 1, ""),
    ("pump_failure T1", "pump_degraded T1 c=0 ramp=4", 1, ""),
    ("pump_degraded T1 c=0 ramp=10", "pump_degraded T1 c=0 ramp=20", 1, ""),
    ("pump_degraded T1 c=0.5 ramp=10", "pump_failure T1", 1, 1.0),
    ("pump_degraded T1 c=0.5", "pump_degraded T1 c=0 ramp=20", 1, 1.0),
    ("pump_degraded T1 c=0 ramp=10", "pump_failure T2", 0, ""),
    ("pump_failure T1 + leak T3 F=4", "leak T3 F=5 + pump_degraded T1 c=0", 1, 0.25),
])
def test_a_failed_pump_and_a_degraded_one_are_one_fault_mode(truth, told, isolated, error):
    """c = 0 is a failed pump, bit for bit (model.md), so either name isolates the other,
    and another tank's pump neither; how far c was told wrong is the magnitude error's:
    a pump left at 0.5 told failed (0) is |0 - 0.5| / 0.5 = 1 off. A failed pump's
    capacity 0 has no relative error: only the leak's counts (|5 - 4| / 4)."""
    found = metrics.diagnosis_metrics(faults.parse(truth), [(7, faults.parse(told))])
    assert (found["isolated"], found["magnitude_error"]) == (isolated, error)


def test_a_pump_failing_over_a_ramp_told_failed_is_scored_against_its_capacity_then():
    """At time 5 of a ramp of 10 the pump has half its capacity: told failed (0), the
    error is |0 - 0.5| / 0.5 = 1."""
    found = metrics.diagnosis_metrics(faults.parse("pump_degraded T1 c=0 ramp=10"),
                                      [(3, faults.parse("pump_failure T1 onset=3"))], end=5.0)
    assert (found["isolated"], found["magnitude_error"]) == (1, 1.0)
