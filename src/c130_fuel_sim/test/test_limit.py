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
