"""The diagnoser against plants whose fault it is not told."""
import copy

import numpy as np
import pytest

from c130_fuel_sim import faults, metrics, model
from c130_fuel_sim.plant import FuelPlant, NoiseSpec
from c130_ftc_controllers import diagnoser, isolability, registry
from c130_ftc_controllers.closed_loop import simulate
from c130_ftc_controllers.diagnoser import Diagnoser, DiagnoserConfig
from c130_ftc_controllers.estimator import EstimatorConfig, LevelEstimator

OPEN = model.ACTIONS[-1]


def diagnose(scenario, sigma=0.0, seed=0, valves=lambda k: OPEN, threshold=12.0):
    """The diagnoser's announcements (decided step, scenario) over a trial flown with
    ``valves``."""
    plant = FuelPlant(NoiseSpec(sigma), scenario=faults.parse(scenario), seed=seed)
    core = Diagnoser(DiagnoserConfig(sensor_noise_sigma=sigma, threshold=threshold))
    said = []
    while True:
        told = core.observe(plant.measure(), plant.valves, plant.step_index)
        if told.changed:
            said.append((told.decided_step, told.scenario))
        if plant.done:
            return said
        plant.step(valves(plant.step_index))


FIRST_SEEN = {row.fault: row.first_step["all open"] for row in isolability.table()}


@pytest.mark.parametrize("scenario", [
    *(f"leak {tank} F={f}" for tank in model.TANKS for f in (4, 8, 16)),
    *(f"pump_failure {tank}" for tank in model.TANKS)])
def test_noiseless_a_leak_or_pump_failure_is_isolated_where_it_first_shows_with_its_magnitude(
        scenario):
    truth = faults.parse(scenario)
    said = diagnose(truth)
    fault = truth.faults[0]
    first = FIRST_SEEN[f"{fault.kind} {fault.component}"]  # any F: a leak shows at once
    assert said, f"{scenario} never diagnosed (it shows from step {first})"
    decided, told = said[0]
    assert decided == first, (scenario, said)
    assert told.known_at(10**6) == truth, (scenario, said)  # the kind, tank and magnitude
    assert len(said) == 1, said                               # and nothing after it


@pytest.mark.parametrize("b", [10.0, -10.0])
@pytest.mark.parametrize("onset", [0, 4])
@pytest.mark.parametrize("tank", model.TANKS)
def test_noiseless_a_biased_sensor_is_isolated_the_reading_after_its_onset_with_its_bias(
        tank, onset, b):
    """The onset's reading jumps by b: a bias explains it at the price of its prior, a leak
    or a failed pump only in part, and the next reading confirms the bias. Its estimate is
    the jump shared with the level's own uncertainty: b w / (w + v), with the prior's
    variance w = 50^2 and the level's v, 0 at step 0 (the full tanks are known) and a
    step's model error 0.05^2 after it (the floating-point floor aside)."""
    truth = faults.parse(f"sensor_bias {tank} b={b:g} onset={onset}")
    said = diagnose(truth)
    assert [(k, [(f.kind, f.component) for f in s.faults]) for k, s in said] == [
        (onset + 1, [("sensor_bias", tank)])], said  # and nothing after it
    (fault,) = said[0][1].faults
    assert fault.onset == onset
    w, v = diagnoser.BIAS_PRIOR_STD ** 2, 0.0 if onset == 0 else 0.05 ** 2
    assert fault.magnitude == pytest.approx(b * w / (w + v), rel=1e-7)


@pytest.mark.parametrize("scenario, seed, first", [
    ("sensor_bias T3 b=-10 onset=8", 1, (8, "leak T3 onset=7")),
    ("sensor_bias T2 b=-10 onset=4", 3, (5, "leak T2 F=16 onset=3"))])
def test_a_negative_bias_first_read_as_a_leak_is_revised_to_the_bias_from_its_onset(
        scenario, seed, first):
    """At sigma 0.02 a bias of -10 reads first as a leak, which explains the jump but for
    the noise while a bias pays for its prior; the leak then drains what the tank keeps,
    and the bias, kept with its own filter and its evidence since the onset, replaces it
    with its onset and its size (built afresh from the leak's filter, which took the jump
    for a level, it was estimated near 0 and never replaced the leak)."""
    truth = faults.parse(scenario)
    said = diagnose(truth, sigma=0.02, seed=seed)
    assert (said[0][0], str(said[0][1])) == first
    assert len(said) == 2, said
    (fault,) = said[1][1].faults
    assert (fault.kind, fault.component, fault.onset) == (
        "sensor_bias", truth.faults[0].component, truth.faults[0].onset)
    assert fault.magnitude == pytest.approx(-10, abs=0.5)


@pytest.mark.parametrize("b, onset", [(-10.0, 4), (10.0, 0)])
@pytest.mark.parametrize("tank", model.TANKS)
def test_in_the_loop_a_noiseless_biased_sensor_is_isolated_as_a_bias_with_its_size(
        tank, b, onset):
    """MPC on the estimator's levels, as a campaign flies it: the bias, not a leak (on
    9a4b6cc a bias of -10 from step 4 was announced as a leak at its onset and never
    revised), and its size within what the level's own uncertainty takes of the jump (a
    step's model error 0.05^2 against the prior's 50^2: a relative 1e-6)."""
    truth = faults.parse(f"sensor_bias {tank} b={b:g} onset={onset}")
    run = simulate(registry.build("mpc"), truth, estimator=LevelEstimator(),
                   diagnoser=Diagnoser())
    said = [(d.decided_step, d.scenario) for d in run.diagnoses if d.changed]
    assert [(k, [(f.kind, f.component, f.onset) for f in s.faults]) for k, s in said] \
        == [(onset + 1, [("sensor_bias", tank, onset)])], said
    assert said[0][1].faults[0].magnitude == pytest.approx(b, rel=1e-5)


@pytest.mark.parametrize("scenario, found", [
    ("leak T1 + sensor_stuck T4", 2), ("leak T2 + sensor_stuck T3", 4),
    ("leak T3 + sensor_stuck T4", 2)])
def test_in_the_loop_a_stuck_sensor_beside_a_leak_is_named_from_the_readings_it_repeats(
        scenario, found):
    """A stuck sensor found beside a leak holds what the old bank's stuck sensor held (its
    reading at the start), so its repeat tells it from a biased sensor or a failed pump at
    once, and its onset is the first of the readings it repeats: 0, before the bank it was
    found in began."""
    truth = faults.parse(scenario)
    run = simulate(registry.build("mpc"), truth, estimator=LevelEstimator(),
                   diagnoser=Diagnoser())
    decided, last = [(d.decided_step, d.scenario) for d in run.diagnoses if d.changed][-1]
    assert decided == found
    assert {(f.kind, f.component) for f in last.faults} == \
        {(f.kind, f.component) for f in truth.faults}
    assert next(f for f in last.faults if f.kind == "sensor_stuck").onset == 0


def test_a_fault_is_named_beside_another_only_when_it_passes_the_threshold_on_its_own():
    """After a first announcement the bank holds pairs (a runner-up of it and one more
    fault): a pair ahead of the base by more than the threshold but of its own single by
    less names the single (the pair's second fault only fits the noise); ahead of both
    singles by the threshold, it names the pair."""
    plant = FuelPlant(scenario=faults.parse("leak T1"))
    core = Diagnoser()
    while not core.observe(plant.measure(), plant.valves, plant.step_index).changed:
        plant.step(OPEN)
    pair = next(h for h, hypothesis in enumerate(core.hypotheses)  # of two leaks, say
                if len(hypothesis) == 2 and not set(hypothesis) & set(core.hypotheses[0])
                and not any(f.sensor for f in hypothesis))
    singles = core.bank.fewer[pair, 1:]
    threshold = core.config.threshold
    for lead, named in ((threshold - 1, singles[0]), (threshold + 1, pair)):
        trial = copy.deepcopy(core)
        trial.cusum[:] = 0.0
        trial.cusum[singles] = 2 * threshold, threshold
        trial.cusum[pair] = 2 * threshold + lead
        assert trial._decide(plant.step_index + 1)
        assert trial.base.known_at(10**6) == faults.Scenario(core.hypotheses[named])


@pytest.mark.parametrize("sigma, seeds", [(0.0, 1), (0.02, 6), (0.05, 6)])
def test_a_fault_free_trial_gets_no_announcement(sigma, seeds):
    flights = {"all open": lambda k: OPEN, "all closed": lambda k: model.ACTIONS[0],
               "alternating": lambda k: model.ACTIONS[(21, 42)[k % 2]]}
    for name, valves in flights.items():
        for seed in range(seeds):
            assert diagnose("none", sigma, seed, valves) == [], (name, seed)


def test_a_wrong_hypothesis_is_revised_when_the_data_contradict_it():
    """A leak in T3 beside a stuck T4 sensor first reads like one fault that explains
    both (T4's pump failed: T4 stays full, T3 drains for it); the next steps contradict it
    (T3 drains faster than the engine alone), and the diagnosis is revised to the pair."""
    said = diagnose("leak T3 + sensor_stuck T4")
    first, last = said[0][1], said[-1][1]
    assert str(first) == "pump_failure T4"
    assert last.known_at(10**6) == faults.parse("leak T3 + sensor_stuck T4"), said


def test_candidates_are_a_distribution_best_first_and_the_confidence_is_the_announced():
    plant = FuelPlant(scenario=faults.parse("leak T2"))
    core = Diagnoser()
    for _ in range(3):
        told = core.observe(plant.measure(), plant.valves, plant.step_index)
        plant.step(OPEN)
    probabilities = [p for _, p in told.candidates]
    assert probabilities == sorted(probabilities, reverse=True) and sum(probabilities) <= 1
    assert told.candidates[0] == ("leak T2", told.confidence)


def test_observations_go_forward_one_step_at_a_time():
    core = Diagnoser()
    core.observe(model.initial_levels(), np.zeros(6), 0)
    with pytest.raises(ValueError, match="step 2 does not follow step 0"):
        core.observe(model.initial_levels(), np.zeros(6), 2)


def test_in_the_loop_the_controller_acts_on_the_diagnosis_from_the_next_step():
    """MPC told what the diagnoser found: the leak is known from the step after the
    measurement that showed it, so the look-ahead drains T1 from then on."""
    run = simulate(registry.build("mpc"), "leak T1", diagnoser=Diagnoser())
    assert [(d.decided_step, str(d.scenario)) for d in run.diagnoses if d.changed] == \
        [(1, "leak T1")]  # decided at step 1, the leak there since step 0
    told_from_two = simulate(registry.build("mpc"), "leak T1", detection_delay=2)
    np.testing.assert_array_equal(run.true_levels, told_from_two.true_levels)


def test_in_the_loop_a_waiting_controller_acts_on_the_verdict_on_its_own_step():
    """With diagnosis_wait, step k acts on the verdict decided at step k (the leak, found
    on step 1, from step 1 on), without it on the verdict on step k - 1 (from step 2);
    so the run is the oracle's told one step late, not two (a leak in TLA: MPC's
    trajectory differs between the two)."""
    class Recording(type(registry.build("mpc"))):
        def act(self, levels, step_index):
            self.acted_on.append(str(self.diagnosis))
            return super().act(levels, step_index)

    runs = {}
    for wait in (True, False):
        controller = Recording()
        controller.acted_on = []
        runs[wait] = simulate(controller, "leak TLA", diagnoser=Diagnoser(),
                              diagnosis_wait=wait)
        # the verdicts at the trial's start, then on steps 0, 1, ...: step k's is at k + 1
        said = [str(d.scenario) for d in runs[wait].diagnoses]
        steps = len(controller.acted_on)
        assert controller.acted_on == said[1 if wait else 0:steps + (1 if wait else 0)]
        assert controller.acted_on[1] == ("leak TLA" if wait else "none")
    for wait, delay in ((True, 1), (False, 2)):
        oracle = simulate(registry.build("mpc"), "leak TLA", detection_delay=delay)
        np.testing.assert_array_equal(runs[wait].true_levels, oracle.true_levels)
    assert not np.array_equal(runs[True].true_levels, runs[False].true_levels)


def test_an_estimator_told_late_filters_the_trial_again_as_if_it_had_known():
    truth = faults.parse("leak T1 + sensor_stuck T4")
    plant = FuelPlant(NoiseSpec(0.02), scenario=truth, seed=5)
    late = LevelEstimator(EstimatorConfig(sensor_noise_sigma=0.02))
    known = LevelEstimator(EstimatorConfig(sensor_noise_sigma=0.02))
    known.diagnose(truth)
    for k in range(6):
        z = plant.measure()
        late.estimate(z, plant.valves, k)
        expected = known.estimate(z, plant.valves, k)
        plant.step(OPEN)
    late.diagnose(truth)
    np.testing.assert_array_equal(late.mean, expected)


def test_diagnosis_metrics_by_hand():
    truth = faults.parse("leak T2 onset=3")
    told = [(-1, faults.NO_FAULT), (0, faults.NO_FAULT), (4, faults.parse("leak T2 F=4")),
            (6, faults.parse("leak T2 F=16"))]
    assert metrics.diagnosis_metrics(truth, told) == {
        "detection_step": 4, "detection_delay_steps": 1, "isolation_delay_steps": 3,
        "isolated": 1, "false_alarm": 0, "missed": 0, "magnitude_error": 1.0,  # |16-8|/8
        "detection_fraction": 1.0}  # an abrupt fault is whole when found
    early = [(-1, faults.NO_FAULT), (1, faults.parse("pump_failure T2"))]
    assert metrics.diagnosis_metrics(truth, early)["false_alarm"] == 1
    assert metrics.diagnosis_metrics(faults.NO_FAULT, early) == {
        "detection_step": 1, "detection_delay_steps": "", "isolation_delay_steps": "",
        "isolated": 0, "false_alarm": 1, "missed": 0, "magnitude_error": "",
        "detection_fraction": ""}
    oracle = [(None, faults.parse("leak T2 onset=5"))]  # told ahead, known from step 5
    assert metrics.diagnosis_metrics(truth, oracle)["detection_delay_steps"] == 2
    assert metrics.diagnosis_metrics(truth, [(None, faults.NO_FAULT)])["missed"] == 1
