"""The controllers in time (model.md, "Time"): a look-ahead of one control period in the
plant's substeps, faults known at times, and the evaluation budget every built-in
controller honours; against model.md's worked values and by hand."""
import numpy as np
import pytest

from c130_fuel_sim import metrics, model
from c130_fuel_sim.plant import FuelPlant, NoiseSpec
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import simulate
from c130_ftc_controllers.controller import trial_seed
from c130_ftc_controllers.mpc import MpcConfig, plan
from c130_ftc_controllers.prediction import PredictionModel

LEAK_T2 = model.parse("leak T2")


def in_time(controller, scenario, plant_dt, control_period, decide=None,
            noise=NoiseSpec(), seed=0):
    """One trial told the truth, the loop closed on FuelPlant directly: measure, decide
    (``controller.act``, or ``decide(measured)``), step. Returns the plant and the
    decisions (or the actions ``decide`` chose)."""
    scenario = model.parse(scenario)
    controller.reset(trial_seed(0, seed))
    controller.diagnose(scenario)
    plant = FuelPlant(noise, plant_dt, scenario, seed, control_period)
    decisions = []
    while not plant.done:
        measured = plant.measure()
        decisions.append(controller.act(measured, len(decisions)) if decide is None
                         else decide(measured))
        plant.step(model.ACTIONS[decisions[-1]] if decide else decisions[-1].valves)
    return plant, decisions


class PastTheEnd(PredictionModel):
    """A look-ahead that takes every substep of the period, the trial's end test never
    applied inside it."""

    def __call__(self, levels, valves, start=0.0):
        levels = np.broadcast_to(levels, np.broadcast_shapes(np.shape(levels),
                                                             np.shape(valves)))
        for _ in range(self.substeps):
            levels = model.step(levels, valves, self.effects, self.dt)
        return levels


@pytest.mark.parametrize("period, total, past_the_end", [(0.25, 102.5, 102.5),
                                                         (1.0, 114.6, 114.9),
                                                         (2.0, 130.1, 130.2)])
def test_one_step_mpc_on_a_t2_leak_at_plant_dt_a_quarter(period, total, past_the_end):
    """model.md's worked values are 102.5, 114.9 and 130.2. Ours stop each look-ahead at
    the substep that ends the trial (model.period), as the plant stops; the values of
    model.md come of a look-ahead that takes the whole last period past the end, and the
    two differ in the last decision alone."""
    mpc = registry.build("mpc", dt=0.25, control_period=period)
    plant, decisions = in_time(mpc, LEAK_T2, 0.25, period)
    found = metrics.trial_metrics(np.array(plant.series), 0.25)
    assert round(found["total_imbalance"], 1) == total
    actions = [d.action for d in decisions]
    past = PastTheEnd(LEAK_T2, 0.25, substeps=round(period / 0.25))
    plant_past, actions_past = in_time(
        mpc, LEAK_T2, 0.25, period,
        decide=lambda measured: plan(measured, past, MpcConfig(), np.random.default_rng(0)))
    found_past = metrics.trial_metrics(np.array(plant_past.series), 0.25)
    assert round(found_past["total_imbalance"], 1) == past_the_end
    assert actions_past[:-1] == actions[:-1]


def test_the_model_predicts_one_control_period_in_the_plants_substeps():
    predict = PredictionModel(LEAK_T2, dt=0.25, substeps=4)
    levels = np.array([90.0, 60, 90, 60, 80, 90])
    ahead = predict(levels, model.ACTIONS)
    expected = np.broadcast_to(levels, (64, 6))
    for _ in range(4):
        expected = model.step(expected, model.ACTIONS, LEAK_T2.effects(), 0.25)
    np.testing.assert_array_equal(ahead, expected)
    assert predict.evaluations == 64 and predict.period == 1.0
    # one-step MPC chooses on the state a period on, not a substep on
    mpc = registry.build("mpc", dt=0.25, control_period=1.0)
    mpc.reset(0)
    mpc.diagnose(LEAK_T2)
    decision = mpc.act(levels, 0)
    assert decision.model_evaluations == 64
    assert decision.action == int(np.argmin(model.imbalance(expected)))


def test_a_diagnosis_is_known_from_its_onset_time():
    # at a period of 0.5 a fault from time 2.5 is known from the sixth decision (t = 2.5)
    controller = registry.build("offline_rl", dt=0.5, control_period=0.5)
    controller.reset(0)
    controller.diagnose(model.parse("leak T2 onset=2.5"))
    for step in range(7):
        controller.act(model.initial_levels(), step)
        assert controller.prediction.scenario == (LEAK_T2 if step >= 5 else model.NO_FAULT)


def test_a_period_must_be_a_whole_multiple_of_dt_and_process_noise_the_papers():
    with pytest.raises(ValueError, match=r"^control_period 0.35 is not a whole multiple of "
                       r"dt 0.1$"):
        registry.build("mpc", dt=0.1, control_period=0.35)
    assert registry.build("mpc", dt=0.1, control_period=0.3).substeps == 3
    assert registry.build("mpc", dt=0.5).control_period == 0.5  # 0: one substep
    with pytest.raises(ValueError, match="process noise .* the paper's period only"):
        registry.build("mpc", control_period=2.0, noise_sigma=0.05, noise_mode="process")


@pytest.mark.parametrize("kind, params, least, why", [
    ("mpc", {}, 64, "horizon 1 at density 1 with no repeated state: 64"),
    ("mpc", {"horizon": 2}, 4160, "horizon 2 at density 1 with no repeated state: 64 + 4096"),
    ("mpc", {"horizon": 3, "density": 0.5}, 33824,
     "horizon 3 at density 0.5 with no repeated state: 32 + 1024 + 32768"),
    ("neural_rl", {}, 64, "the 64 look-aheads its features hold"),
    ("offline_rl", {}, 3, "its learning's longest look-ahead action, H = 3 time units: 3 "
     "control periods"),
    ("online_rl", {}, 67, "an exploring step's 64 neighbours and its learning's longest "
     "look-ahead action, H = 3 time units: 3 control periods"),
    ("online_rl", {"dt": 0.25, "control_period": 0.5}, 70, "an exploring step's 64 "
     "neighbours and its learning's longest look-ahead action, H = 3 time units: 6 control "
     "periods"),
    ("offline_rl", {"control_period": 4.0}, 1, "its learning's longest look-ahead action, "
     "H = 3 time units: 1 control period"),
])
def test_a_budget_below_what_one_decision_needs_is_refused_naming_the_least(kind, params,
                                                                          least, why):
    assert registry.build(kind, evaluation_budget=least, **params).evaluation_budget == least
    if least == 1:
        return  # 0 is no budget
    with pytest.raises(ValueError) as refused:
        registry.build(kind, evaluation_budget=least - 1, **params)
    assert str(refused.value) == (f"evaluation_budget {least - 1} is below what one {kind} "
                                  f"decision needs: {least} model evaluations ({why})")


@pytest.mark.parametrize("kind", ["none", "all_open", "random"])
def test_a_baseline_takes_any_budget(kind):
    assert registry.build(kind, evaluation_budget=1).evaluation_budget == 1
    assert registry.build(kind).evaluation_budget is None  # 0: none


SCENARIOS = ("leak T1", "leak T3 F=4", "pump_failure T1", "valve_stuck_open V2 + leak T4",
             "leak TLA onset=6", "pump_failure T3 + leak T1 onset=3", "none")


def test_no_decision_spends_over_its_budget():
    """A property over controllers, scenarios, budgets, noise and periods, drawn from one
    seeded generator: every decision of every trial within its budget, the first (the
    start-up learning) included."""
    rng = np.random.default_rng(2024)
    for case in range(28):
        kind = sorted(registry.BUILT_IN)[case % len(registry.BUILT_IN)]
        dt, period = [(1.0, 0.0), (0.5, 1.0), (0.25, 0.5)][int(rng.integers(3))]
        params = {"dt": dt, "control_period": period}
        if kind == "mpc":
            params |= {"horizon": int(rng.integers(1, 3)),
                       "density": float(rng.choice([1.0, 0.5])),
                       "mpc_cost": str(rng.choice(["lowest", "path"]))}
        if kind == "online_rl":
            params["epsilon"] = float(rng.choice([0.4, 1.0]))
        least = registry.build(kind, **params).least_decision()[0]
        budget = int(np.exp(rng.uniform(np.log(max(least, 1)), np.log(20_000))))
        scenario = SCENARIOS[int(rng.integers(len(SCENARIOS)))]
        noise = NoiseSpec(float(rng.choice([0.0, 0.05])))
        _, decisions = in_time(registry.build(kind, evaluation_budget=budget, **params),
                               scenario, dt, period or dt, noise=noise, seed=case)
        spent = [d.model_evaluations for d in decisions]
        assert max(spent) <= budget, (kind, params, budget, scenario, spent)


def test_what_can_use_more_spends_more_and_what_cannot_spends_the_same():
    def spent(kind, budget, **params):
        run = simulate(registry.build(kind, evaluation_budget=budget, **params), "leak T2",
                       NoiseSpec(0.02), plant_seed=4)
        return [d.model_evaluations for d in run.decisions]
    mpc = {budget: np.mean(spent("mpc", budget)) for budget in (64, 4160, 300_000)}
    assert mpc[64] == 64 < mpc[4160] < mpc[300_000]
    online = {budget: np.mean(spent("online_rl", budget, epsilon=1.0)[1:])
              for budget in (67, 200, 2000)}
    assert online[67] < online[200] < online[2000]
    for budget in (64, 10_000):
        assert set(spent("neural_rl", budget)) == {64}
        assert spent("offline_rl", budget)[1:] == [0] * (len(spent("offline_rl", budget)) - 1)
        assert set(spent("all_open", budget)) == {0}
