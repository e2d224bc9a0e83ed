"""The tie rule (model.md, "Ties") on costs built to tie exactly, nearly (closer than the
tolerance) and not quite (just farther apart than it)."""
import numpy as np
import pytest
from numba import njit

from c130_fuel_sim import ties


def test_an_exact_tie_goes_to_the_first_position():
    assert ties.lowest(np.array([3.0, 1.0, 2.0, 1.0, 1.0])) == 1


@pytest.mark.parametrize("scale", [1e-3, 1.0, 39.39, 1e6])
def test_costs_closer_than_the_tolerance_are_equal_and_farther_ones_are_not(scale):
    tolerance = 1e-9 * max(1.0, scale)
    # the lower cost sits at the higher position, as rounding put it in the trial
    assert ties.lowest(np.array([scale + 0.5 * tolerance, 7.0 * scale, scale])) == 0
    assert ties.lowest(np.array([scale + 2.0 * tolerance, 7.0 * scale, scale])) == 2


def test_below_one_the_tolerance_is_absolute_and_negative_costs_compare_by_size():
    assert ties.lowest(np.array([1e-12, 0.0])) == 0
    assert ties.lowest(np.array([3e-9, 0.0])) == 1
    assert ties.lowest(np.array([-100.0 + 5e-8, -100.0])) == 0    # tolerance 1e-7 at 100
    assert ties.lowest(np.array([-100.0 + 2e-7, -100.0])) == 1


def test_a_maximiser_passes_the_negated_values():
    q = np.array([5.0, 8.0 - 1e-12, 8.0, 2.0])
    assert ties.lowest(-q) == 1 and int(np.argmax(q)) == 2


def test_ceiling_is_the_highest_equal_cost():
    assert ties.ceiling(0.5) == 0.5 + 1e-9
    np.testing.assert_array_equal(ties.ceiling(np.array([-2.0, 4.0])),
                                  [-2.0 + 2e-9, 4.0 + 4e-9])


def test_snapped_costs_sort_equal_ones_by_position():
    costs = np.array([2.0, 1.0 + 4e-10, 3.0, 1.0, 1.0 + 3e-9, 2.0 - 1e-12])
    np.testing.assert_array_equal(ties.snapped(costs), [2.0 - 1e-12, 1.0, 3.0, 1.0,
                                                        1.0 + 3e-9, 2.0 - 1e-12])
    assert list(np.lexsort((ties.snapped(costs),))) == [1, 3, 4, 0, 5, 2]
    assert list(np.argsort(costs, kind="stable")) == [3, 1, 4, 5, 0, 2]  # what floats say


def test_the_first_of_the_snapped_order_is_the_lowest():
    rng = np.random.default_rng(7)
    for _ in range(200):
        costs = rng.integers(0, 5, 12) + rng.choice([0.0, 3e-10, -3e-10, 5e-9], 12)
        assert int(np.argmin(ties.snapped(costs))) == ties.lowest(costs), costs


def test_a_compiled_kernel_calls_the_same_rule():
    @njit
    def best_of_rows(values):
        return [ties.state_lowest(-values[i]) for i in range(values.shape[0])]

    values = np.array([[1.0, 2.0 - 1e-10, 2.0], [4.0, 4.0, 3.0]])
    assert best_of_rows(values) == [1, 0] == [ties.lowest(-row) for row in values]
