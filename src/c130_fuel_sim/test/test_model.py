"""The model against values computed by hand from model.md's equations."""
import numpy as np
import pytest

from c130_fuel_sim import metrics, model
from c130_fuel_sim.plant import FuelPlant, NoiseSpec, run_trial

FULL = [100.0] * 6
CLOSED = [0] * 6
T1_LEAK = model.parse("leak T1").effects()


def valves(*open_names):
    return [1 if name in open_names else 0 for name in model.VALVES]


@pytest.mark.parametrize("levels, expected", [
    # both sides have the demand: each side's outer tank gives 10
    (FULL, [90, 100, 100, 100, 100, 90]),
    # the left drains outer, then inner, then auxiliary: 5 + 3 + 2
    ([5, 3, 50, 50, 50, 50], [0, 0, 48, 50, 50, 40]),
    # only the left has 10: the right gives its 6, the left covers the deficit (14)
    ([20, 0, 0, 4, 2, 0], [6, 0, 0, 0, 0, 0]),
    # only the right has 10: the mirror image
    ([0, 2, 4, 0, 0, 20], [0, 0, 0, 0, 0, 6]),
    # the left has 10 but not all of the right's deficit: it gives all its 12
    ([12, 0, 0, 0, 0, 3], [0, 0, 0, 0, 0, 0]),
    # neither side has 10: each gives everything
    ([3, 2, 1, 4, 0, 1], [0, 0, 0, 0, 0, 0]),
])
def test_pump_allocation_branches(levels, expected):
    np.testing.assert_allclose(model.step(levels, CLOSED), expected)


def test_transfer_with_two_open_valves():
    # after pumping T1 = 90, T2 = 100; conduit mean 95; each closes 1/4 of its gap
    np.testing.assert_allclose(model.step(FULL, valves("V1", "V2")),
                               [91.25, 98.75, 100, 100, 100, 90])


def test_transfer_with_three_open_valves():
    # post-pump 90, 100, 90 open: mean 280/3
    mean = 280 / 3
    expected = [90 + (mean - 90) / 4, 100 + (mean - 100) / 4, 100, 100, 100,
                90 + (mean - 90) / 4]
    np.testing.assert_allclose(model.step(FULL, valves("V1", "V2", "V4")), expected)


def test_no_open_valve_moves_no_fuel_between_tanks():
    np.testing.assert_allclose(model.step([50, 10, 90, 20, 70, 30], CLOSED),
                               [40, 10, 90, 20, 70, 20])


def test_leak_drains_one_eighth_of_the_post_pump_level():
    np.testing.assert_allclose(model.step(FULL, CLOSED, T1_LEAK),
                               [90 - 90 / 8, 100, 100, 100, 100, 90])


def test_leak_and_transfer_act_together_on_post_pump_levels():
    # T1: 90 + (95 - 90)/4 - 90/8 = 80; T2: 100 + (95 - 100)/4 = 98.75
    np.testing.assert_allclose(model.step(FULL, valves("V1", "V2"), T1_LEAK),
                               [80, 98.75, 100, 100, 100, 90])


def test_leak_respects_its_onset_step():
    leak = model.parse("leak TLA F=4 onset=2")
    np.testing.assert_array_equal(leak.effects(1)[model.DRAIN], np.zeros(6))
    np.testing.assert_array_equal(leak.effects(2)[model.DRAIN], [0, 0, 0.25, 0, 0, 0])


def test_levels_never_go_below_zero():
    # Post-pump T1 = 40; a leak with F = 0.5 drains 2 * 40 = 80 of it in a step: the
    # unclipped level would be -40, and the model clips it to 0 (the other tanks as usual).
    effects = model.parse("leak T1 F=0.5").effects()
    assert 40 - effects[model.DRAIN, 0] * 40 == -40
    np.testing.assert_array_equal(model.step([50.0] * 6, CLOSED, effects),
                                  [0, 50, 50, 50, 50, 40])


def test_batch_step_equals_one_at_a_time():
    levels = np.array([70, 35, 90, 20, 64, 50.0])
    batch = model.step(levels, model.ACTIONS, T1_LEAK)
    assert batch.shape == (64, 6)
    for action, expected in zip(model.ACTIONS, batch):
        np.testing.assert_array_equal(model.step(levels, action, T1_LEAK), expected)
    states = np.stack([levels, np.full(6, 50.0)])
    many = model.step(states[:, None, :], model.ACTIONS[None], T1_LEAK)
    assert many.shape == (2, 64, 6)
    np.testing.assert_array_equal(many[0], batch)


def test_a_state_has_the_same_numbers_alone_and_in_any_batch():
    # Sums run tank by tank in a fixed order, so no batch shape (nor BLAS kernel) changes
    # the last bit: MPC's ties, decided by these bits, are decided the same everywhere.
    states = np.random.default_rng(3).random((500, 6)) * 100
    in_batch = {name: getattr(model, name)(states)
                for name in ("imbalance", "total_fuel", "reward", "hierarchy", "is_terminal")}
    stepped = model.step(states, model.ACTIONS[states.shape[0] % 64], T1_LEAK)
    for i in range(0, len(states), 37):
        for name, values in in_batch.items():
            assert getattr(model, name)(states[i]) == values[i], name
        np.testing.assert_array_equal(model.step(states[i], model.ACTIONS[500 % 64], T1_LEAK),
                                      stepped[i])
    moments = states @ model.MOMENT_ARMS
    ordered = sum(states[:, i] * model.MOMENT_ARMS[i] for i in range(6))  # tank by tank
    np.testing.assert_array_equal(in_batch["imbalance"], np.abs(ordered))
    np.testing.assert_allclose(in_batch["imbalance"], np.abs(moments), rtol=1e-9, atol=1e-9)


def test_action_numbering():
    assert model.ACTIONS.shape == (64, 6)
    np.testing.assert_array_equal(model.ACTIONS[0], CLOSED)
    np.testing.assert_array_equal(model.ACTIONS[63], [1] * 6)
    np.testing.assert_array_equal(model.ACTIONS[32], valves("V1"))
    np.testing.assert_array_equal(model.action_index(model.ACTIONS), np.arange(64))


def test_imbalance_reward_hierarchy_by_hand():
    levels = np.array([100, 90, 80, 70, 60, 50.0])
    # 3(100-50) + 2(90-60) + (80-70) = 150 + 60 + 10
    assert model.imbalance(levels) == 220
    assert model.imbalance(levels[::-1]) == 220
    assert model.reward(FULL) == pytest.approx(2.0)
    assert model.reward(levels) == pytest.approx(450 / 600 + 1 / 221)
    # H = 1 + floor(log10(1 + D))
    for d, h in ((0, 1), (8.9, 1), (9, 2), (98, 2), (99, 3), (220, 3)):
        assert model.hierarchy([d / 3, 0, 0, 0, 0, 0]) == h, d


def test_terminal_test_is_total_at_most_five():
    assert model.is_terminal([1, 1, 1, 1, 1, 0])
    assert not model.is_terminal([1, 1, 1, 1, 1, 0.01])


def test_fuel_accounting_engine_demand_plus_leak():
    """What leaves the tanks in a step is the engines' 20 plus the leak's P_T1 / 8,
    where P_T1 = T1 - 10 while the outer tank alone feeds the left engine."""
    run = run_trial(FuelPlant(scenario=model.paper_scenario(1)), lambda measured, k: CLOSED)
    levels = run["true_levels"]
    for before, after in zip(levels[:-1], levels[1:]):
        if before[0] < 10:
            break
        leaked = (before[0] - 10) / 8
        assert before.sum() - after.sum() == pytest.approx(20 + leaked)
    # Transfers move fuel but never make or lose it.
    rng = np.random.default_rng(1)
    state = np.array([80, 30, 65, 90, 10, 55.0])
    for action in model.ACTIONS[rng.integers(0, 64, 20)]:
        assert model.step(state, action).sum() == pytest.approx(model.step(state, CLOSED).sum())


@pytest.mark.parametrize("left, right", [(1, 6), (2, 5), (3, 4)])
def test_mirror_leaks_give_the_same_imbalance_series(left, right):
    rng = np.random.default_rng(left)
    actions = model.ACTIONS[rng.integers(0, 64, 40)]
    runs = [run_trial(FuelPlant(scenario=model.paper_scenario(fault)), policy)
            for fault, policy in ((left, lambda m, k: actions[k]),
                                  (right, lambda m, k: actions[k][::-1]))]
    a, b = (metrics.imbalance_series(run["true_levels"]) for run in runs)
    np.testing.assert_allclose(a, b, atol=1e-9)
    np.testing.assert_allclose(runs[0]["true_levels"], runs[1]["true_levels"][:, ::-1])


# Steps of the all-closed trial per fault: with no leak the engines draw 20 a step from
# 600 (30 steps to the goal's 5); a leak takes 1/8 of its tank each step on top, the more
# the fuller that tank stays: an inner or auxiliary tank's (the pumps empty the outer
# tanks first) ends the trial sooner than an outer one's.
OPEN_LOOP_STEPS = {0: 30, 1: 29, 2: 26, 3: 26, 4: 26, 5: 26, 6: 29}


@pytest.mark.parametrize("fault", range(7))
def test_open_loop_trial_per_fault(fault):
    run = run_trial(FuelPlant(scenario=model.paper_scenario(fault)), lambda measured, k: CLOSED)
    levels = run["true_levels"]
    np.testing.assert_array_equal(levels[0], FULL)
    assert len(levels) - 1 == OPEN_LOOP_STEPS[fault]
    assert model.is_terminal(levels[-1]) and not model.is_terminal(levels[-2])
    series = metrics.imbalance_series(levels)
    if fault == 0:
        assert series.max() == 0
    else:
        assert series.max() > 50
        # the leaking tank is never fuller than its mirror image
        mirror = model.N_TANKS - fault
        assert (levels[:, fault - 1] <= levels[:, mirror] + 1e-9).all()


def test_sensor_noise_perturbs_only_measurements():
    sigma, seed = 0.05, 7
    plant = FuelPlant(noise=NoiseSpec(sigma, "sensor"), seed=seed)
    expected_gain = np.random.default_rng(seed).normal(1.0, sigma, 6)
    np.testing.assert_allclose(plant.measure(), 100 * expected_gain)
    plant.step(CLOSED)
    np.testing.assert_allclose(plant.levels, [90, 100, 100, 100, 100, 90])


def test_process_noise_perturbs_the_state_after_each_step():
    sigma, seed = 0.05, 7
    plant = FuelPlant(noise=NoiseSpec(sigma, "process"), seed=seed)
    np.testing.assert_array_equal(plant.measure(), FULL)
    gain = np.random.default_rng(seed).normal(1.0, sigma, 6)
    plant.step(CLOSED)
    np.testing.assert_allclose(plant.levels, np.array([90, 100, 100, 100, 100, 90]) * gain)
    np.testing.assert_array_equal(plant.measure(), plant.levels)


def test_same_seed_same_noisy_trial_and_reset_restores():
    def run(seed):
        plant = FuelPlant(noise=NoiseSpec(0.1, "sensor"), scenario=model.paper_scenario(2), seed=seed)
        return run_trial(plant, lambda measured, k: measured > measured.mean())
    a, b, c = run(3), run(3), run(4)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert not np.array_equal(a["measured_levels"], c["measured_levels"])


def test_invalid_scenarios_and_noise_are_refused():
    with pytest.raises(ValueError, match="fault"):
        model.paper_scenario(7)
    with pytest.raises(ValueError, match="leak constant 0 is out of range"):
        model.paper_scenario(1, leak_constant=0)
    with pytest.raises(ValueError, match="sigma"):
        NoiseSpec(-0.1)
    with pytest.raises(ValueError, match="mode"):
        NoiseSpec(0.1, "thermal")


def test_metrics_on_a_hand_computed_series():
    series = [0.0, 2.0, 4.0, 2.0]
    assert metrics.max_imbalance(series) == 4.0
    assert metrics.total_imbalance(series) == 1 + 3 + 3
    levels = np.zeros((3, 6))
    levels[:, 0] = [0, 1, 2]        # D = 3 * T1 = 0, 3, 6
    assert metrics.trial_metrics(levels) == {"steps": 2, "max_imbalance": 6.0,
                                             "total_imbalance": 1.5 + 4.5,
                                             "stranded_fuel": 2.0, "duration": 2.0}
    # substeps of a quarter: the same states, a quarter of the time between them
    assert metrics.trial_metrics(levels, 0.25) == {"steps": 2, "max_imbalance": 6.0,
                                                   "total_imbalance": (1.5 + 4.5) * 0.25,
                                                   "stranded_fuel": 2.0, "duration": 0.5}


def test_confidence_interval_by_hand():
    # mean 5, sample sd sqrt(10/4) for [3, 4, 5, 6, 7]; t(4) = 2.776
    mean, low, high = metrics.mean_ci95([3, 4, 5, 6, 7])
    half = 2.776 * np.sqrt(2.5) / np.sqrt(5)
    assert (mean, low, high) == pytest.approx((5, 5 - half, 5 + half))
    assert metrics.t_975(35) == 2.042 and metrics.t_975(500) == 1.96
    assert np.isnan(metrics.mean_ci95([1.0])[1])


def test_a_shares_interval_is_wilsons_by_hand():
    # 5 of 5: centre (1 + 1.96^2 / 10) / (1 + 1.96^2 / 5) = 0.7828, half
    # 1.96 sqrt(1.96^2 / 100) / 1.7683 = 0.2172, so [0.5655, 1]; 0 of 10: [0, 0.2775]
    assert metrics.share_ci95([1] * 5) == pytest.approx((1.0, 0.5655, 1.0), abs=1e-4)
    assert metrics.share_ci95([0] * 10) == pytest.approx((0.0, 0.0, 0.2775), abs=1e-4)
    # 1 of 2: centre 0.5, half 1.96 sqrt(0.125 + 0.9604 / 4) / 2.9208 = 0.4055
    assert metrics.share_ci95([1, 0]) == pytest.approx((0.5, 0.0945, 0.9055), abs=1e-4)
    assert all(np.isnan(metrics.share_ci95([])))


def test_paired_difference_by_hand():
    # differences [1, 2, 3, 2]: mean 2, sample sd sqrt(2/3); t(3) = 3.182
    mean, low, high = metrics.paired_difference([5, 7, 9, 6], [4, 5, 6, 4])
    half = 3.182 * np.sqrt(2 / 3) / 2
    assert (mean, low, high) == pytest.approx((2, 2 - half, 2 + half))
    # the same two samples unpaired: their spread is the trials', not the differences'
    _, wide_low, wide_high = metrics.unpaired_difference([5, 7, 9, 6], [4, 5, 6, 4])
    assert wide_high - wide_low > 2 * (high - low)
    with pytest.raises(ValueError, match="paired values must match"):
        metrics.paired_difference([1, 2, 3], [1, 2])


def test_welch_difference_by_hand():
    # means 6.75 and 4.75; variances of the means 2.9167/4 and 0.9167/4; Welch's df
    # (0.9583)^2 / ((0.7292^2 + 0.2292^2) / 3) = 4.73 -> 4, t(4) = 2.776
    mean, low, high = metrics.unpaired_difference([5, 7, 9, 6], [4, 5, 6, 4])
    half = 2.776 * np.sqrt(2.9167 / 4 + 0.9167 / 4)
    assert mean == pytest.approx(2.0)
    assert (low, high) == pytest.approx((2 - half, 2 + half), abs=1e-3)
