"""The limit search against hand-computed values and exhaustive enumeration."""
import numpy as np
import pytest

from c130_fuel_sim import limit, metrics, model


def test_no_leak_keeps_the_aircraft_balanced_whatever_the_valves():
    found = limit.search(model.paper_scenario(0), beam=16)
    assert (found.max_imbalance, found.total_imbalance) == (0.0, 0.0)


def test_one_step_limit_for_a_left_outer_leak_by_hand():
    # After pumping P = [90, 100, 100, 100, 100, 90] and T1 loses 90/8 = 11.25: closed
    # valves leave m.L = 3 * -11.25 = -33.75. The best single step opens V1, VRA and V3:
    # their mean is 96.67, T1 gains 6.67/4 = 1.667 (x3 = 5.0), TRA and T3 give 0.833 each
    # (x1 and x2 = 2.5): D_1 = 33.75 - 7.5 = 26.25 and the trapezoid total is 13.125.
    found = limit.search(model.paper_scenario(1), beam=1, horizon=1)
    assert found.max_imbalance == pytest.approx(26.25)
    assert found.total_imbalance == pytest.approx(13.125)
    assert found.actions == (int(model.action_index([1, 0, 0, 1, 1, 0])),)
    assert limit.exhaustive(model.paper_scenario(1), horizon=1) == pytest.approx((26.25, 13.125))


def test_the_limit_of_a_left_auxiliary_leak_is_5_by_hand():
    # After pumping P = [90, 100, 100, 100, 100, 90] TLA (arm 1) loses 100/8 = 12.5: closed
    # valves leave m.L = -12.5. Opening V1, VRA and V3 moves 7.5 back, as for the T1 leak
    # above (T1 +1.667 x 3, TRA -0.833 x -1, T3 -0.833 x -2): D_1 = 5.0, trapezoid 2.5. No
    # trial's maximum is below its first step's, and the whole trial's search meets it.
    found = limit.search(model.paper_scenario(3), beam=1, horizon=1)
    assert (found.max_imbalance, found.total_imbalance) == pytest.approx((5.0, 2.5))
    assert found.actions == (int(model.action_index([1, 0, 0, 1, 1, 0])),)
    assert limit.exhaustive(model.paper_scenario(3), horizon=1) == pytest.approx((5.0, 2.5))
    assert limit.search(model.paper_scenario(3), beam=64).max_imbalance == pytest.approx(5.0)


@pytest.mark.parametrize("fault", [1, 2, 3])
def test_beam_search_finds_the_exhaustive_optimum_over_three_steps(fault):
    leak = model.paper_scenario(fault)
    found = limit.search(leak, beam=64, horizon=3)
    assert (found.max_imbalance, found.total_imbalance) == pytest.approx(
        limit.exhaustive(leak, horizon=3), abs=1e-9)


@pytest.mark.parametrize("fault", range(1, 7))
def test_whole_trial_limit_is_a_real_sequence_and_its_maximum_is_exact(fault):
    leak = model.paper_scenario(fault)
    found = limit.search(leak, beam=256)
    replayed = metrics.trial_metrics(limit.replay(leak, found.actions))
    assert model.is_terminal(limit.replay(leak, found.actions)[-1])
    assert replayed["max_imbalance"] == pytest.approx(found.max_imbalance, abs=1e-9)
    assert replayed["total_imbalance"] == pytest.approx(found.total_imbalance, abs=1e-9)
    assert limit.max_lower_bound(leak) == pytest.approx(found.max_imbalance, abs=1e-9)


def test_mirror_leaks_have_the_same_limit():
    left, right = limit.search(model.paper_scenario(2), beam=64), limit.search(model.paper_scenario(5), beam=64)
    assert left.max_imbalance == pytest.approx(right.max_imbalance)
    assert left.total_imbalance == pytest.approx(right.total_imbalance)
    assert not np.array_equal(left.actions, right.actions)


def _colliding_rows():
    """Two rows that differ in their last two columns and hash alike."""
    multiplier, mask = 0x9E3779B97F4A7C15, 2**64 - 1
    base = np.array([1.5, 2.0, 3.25, 4.0, 5.0, 6.0])
    bits = base.view(np.uint64).astype(object)  # Python ints: the wrap is done by hand
    key = 0
    for value in bits[:4]:
        key = (key * multiplier ^ int(value)) & mask if key else int(value)
    for step in range(1, 10_000):
        other4 = int(bits[4]) + step
        wanted = ((key * multiplier ^ int(bits[4])) * multiplier ^ int(bits[5])) & mask
        other5 = (wanted ^ ((key * multiplier ^ other4) * multiplier)) & mask
        row = base.copy()
        row[4:] = np.array([other4, other5], dtype=np.uint64).view(np.float64)
        if np.isfinite(row).all():
            return base, row
    raise AssertionError("no finite colliding row found")


@pytest.mark.parametrize("case", ["random", "signed_zero", "empty", "collision"])
def test_first_of_each_finds_what_numpys_unique_finds(case):
    rng = np.random.default_rng(3)
    rows = np.round(rng.integers(0, 3, size=(500, 6)) * 0.5, 9)
    if case == "signed_zero":
        rows[::7, 2] = -0.0  # -0.0 and 0.0 are one state
    elif case == "empty":
        rows = rows[:0]
    elif case == "collision":
        first, other = _colliding_rows()
        rows = np.vstack([first, other, first, rows, other])
    _, expected = np.unique(rows, axis=0, return_index=True)
    np.testing.assert_array_equal(limit._first_of_each(rows), np.sort(expected))


# --- the tie rule (model.md, "Ties") in every ordering of the search --------------------------

def test_the_ranking_takes_values_within_the_tolerance_as_equal_and_keeps_their_order():
    worst = np.array([5.0, 2.0 + 1e-12, 2.0, 2.0, 2.0 + 1e-8])
    total = np.array([1.0, 7.0, 7.0 + 3e-9, 6.0, 1.0])
    # 1 and 2 are equal in both (7e-9 is the tolerance at 7), so they keep their order;
    # 3 has the lower total; 4's maximum is apart by more than 2e-9
    assert list(limit._rank(worst, total)) == [3, 1, 2, 4, 0]
    assert list(np.lexsort((total, worst))) == [3, 2, 1, 4, 0]   # what floats alone say


def test_of_equal_finished_trials_the_lowest_valve_sequence_is_reported():
    worst = np.array([3.0, 3.0 - 1e-12, 3.0, 4.0])
    total = np.array([9.0, 9.0, 9.0 - 1e-12, 1.0])
    paths = np.array([[5, 9], [5, 2], [7, 0], [0, 0]])
    assert limit._best_of_step(worst, total, paths) == (3.0 - 1e-12, 9.0, (5, 2))
    found = [(3.0, 9.0, (5, 9, 1)), (3.0 + 1e-12, 9.0, (5, 2)), (3.0, 8.0, (6,))]
    assert limit._best(found) == (3.0, 8.0, (6,))
    assert limit._best(found[:2]) == (3.0 + 1e-12, 9.0, (5, 2))


def test_where_every_sequence_ties_the_search_reports_all_valves_closed():
    # No fault: every symmetric setting keeps D = 0 at every step, all closed among them
    found = limit.search(model.paper_scenario(0), beam=16)
    assert found.actions == (0,) * len(found.actions) and len(found.actions) > 20


@pytest.mark.parametrize("scenario", ["pump_failure T1", "leak T1"])
def test_the_exhaustive_answer_is_the_best_by_the_rule(scenario):
    worst, total = limit.exhaustive(scenario, horizon=2)
    found = limit.search(scenario, beam=64 * 64, horizon=2)
    assert (found.max_imbalance, found.total_imbalance) == (worst, total)


# --- in time (model.md, "Time"): substeps and control periods ---------------------------------

def _held(scenario, actions, substeps: int, dt: float = 1.0) -> np.ndarray:
    """The true levels at every substep of the trial that holds each of ``actions`` for
    ``substeps`` substeps of ``dt``, by ``model.step`` one substep at a time, the end test
    after each: the search's plant, by hand."""
    scenario = model.parse(scenario)
    levels = [model.initial_levels()]
    for action in actions:
        for _ in range(substeps):
            start = (len(levels) - 1) * dt
            levels.append(model.step(levels[-1], model.ACTIONS[action],
                                     scenario.effects(start), dt))
            if model.is_terminal(levels[-1], scenario.effects(start + dt)):
                return np.array(levels)
    return np.array(levels)


def test_at_the_papers_period_the_search_is_the_one_before_time_bit_for_bit():
    # What the search gave before it knew substeps (commit 24319c6), to the last bit
    found = limit.search("leak T1", beam=256, dt=1.0, control_period=1.0)
    assert (found.max_imbalance, found.total_imbalance) == (31.093749999999943,
                                                            88.15457552764212)
    assert len(found.actions) == 28
    found = limit.search("pump_failure T1 onset=4", beam=256)
    assert (found.max_imbalance, found.total_imbalance) == (27.54504450879007,
                                                            83.08788584013877)
    assert limit.exhaustive("pump_failure T1", 2) == (1.6666666666666288, 1.6666666666666288)


@pytest.mark.parametrize("scenario", ["leak T1", "leak T1 onset=1", "pump_failure T1"])
def test_a_period_of_two_is_the_best_of_every_pair_of_actions_held_two_steps(scenario):
    # Every sequence of two actions, each held for two substeps of 1 (4096 of them, by
    # hand); the onset at 1 falls inside the first period
    series = np.array([model.imbalance(_held(scenario, (first, second), 2))
                       for first in range(64) for second in range(64)])
    worst = series.max(axis=1)
    total = ((series[:, 1:] + series[:, :-1]) / 2.0).sum(axis=1)
    best_max = worst.min()
    best_total = total[worst <= best_max + 1e-9].min()
    found = limit.search(scenario, beam=64 * 64, horizon=2, control_period=2.0)
    assert (found.max_imbalance, found.total_imbalance) == pytest.approx(
        (best_max, best_total), abs=1e-9)
    assert limit.exhaustive(scenario, 2, control_period=2.0) == pytest.approx(
        (best_max, best_total), abs=1e-9)
    np.testing.assert_array_equal(
        limit.replay(scenario, found.actions, control_period=2.0),
        _held(scenario, found.actions, 2))


@pytest.mark.parametrize("scenario", ["leak T2", "pump_failure T1"])
def test_a_whole_trial_at_a_period_of_two_is_its_actions_held_two_steps(scenario):
    found = limit.search(scenario, beam=64, control_period=2.0)
    levels = limit.replay(scenario, found.actions, control_period=2.0)
    np.testing.assert_array_equal(levels, _held(scenario, found.actions, 2))
    # the same states at a period of 1 with each action twice: the trial may end inside
    # its last period of 2
    doubled = [action for action in found.actions for _ in range(2)][:len(levels) - 1]
    np.testing.assert_array_equal(limit.replay(scenario, doubled), levels)
    assert len(levels) - 1 in (2 * len(found.actions), 2 * len(found.actions) - 1)
    pumps = model.parse(scenario).effects()
    assert model.is_terminal(levels[-1], pumps) and not model.is_terminal(levels[-2], pumps)
    replayed = metrics.trial_metrics(levels)
    assert replayed["max_imbalance"] == pytest.approx(found.max_imbalance, abs=1e-9)
    assert replayed["total_imbalance"] == pytest.approx(found.total_imbalance, abs=1e-9)


def test_at_substeps_the_metrics_are_those_of_every_substep_with_its_spacing():
    found = limit.search("leak T1", beam=16, dt=0.25, control_period=1.0)
    levels = limit.replay("leak T1", found.actions, dt=0.25, control_period=1.0)
    np.testing.assert_array_equal(levels, _held("leak T1", found.actions, 4, dt=0.25))
    replayed = metrics.trial_metrics(levels, plant_dt=0.25)
    assert replayed["max_imbalance"] == pytest.approx(found.max_imbalance, abs=1e-9)
    assert replayed["total_imbalance"] == pytest.approx(found.total_imbalance, abs=1e-9)
    assert found.total_imbalance != pytest.approx(
        metrics.trial_metrics(levels)["total_imbalance"])  # the spacing counts


def test_halving_the_substep_about_halves_the_change_of_the_limit():
    # At a control period of 1, leak T1's limit at plant_dt 1/2 ... 1/16 (measured: maxima
    # 32.594, 33.438, 33.876, 34.123, totals 101.05, 108.43, 111.79, 113.33 at a beam of
    # 64): each change about half the one before, the substeps' first order
    found = [limit.search("leak T1", beam=64, dt=dt, control_period=1.0)
             for dt in (1 / 2, 1 / 4, 1 / 8, 1 / 16)]
    for metric in ("max_imbalance", "total_imbalance"):
        change = np.diff([getattr(f, metric) for f in found])
        assert (change > 0).all()
        assert change[1:] / change[:-1] == pytest.approx([0.5, 0.5], abs=0.1), metric


def test_a_period_that_is_not_a_multiple_of_the_substep_is_refused():
    with pytest.raises(ValueError, match="control_period"):
        limit.search("leak T1", beam=1, dt=0.3, control_period=1.0)
