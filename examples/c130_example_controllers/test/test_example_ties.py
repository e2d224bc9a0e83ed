"""The example plugins decide ties by model.md's rule, as the built-in controllers do."""
import numpy as np
import pytest

from c130_example_controllers.learned_policy import N_INPUTS, act
from c130_example_controllers.train import elites


@pytest.mark.parametrize("apart, chosen", [(0.0, 10), (5e-10, 10), (2e-8, 40)])
def test_the_learned_policy_takes_the_lowest_of_equal_scores(apart, chosen):
    # Only the bias input counts: action 10 scores 9 - apart, action 40 scores 9, the
    # others 5 (the tolerance at 9 is 9e-9)
    weights = np.zeros((64, N_INPUTS))
    weights[:, -1] = 5.0
    weights[10, -1], weights[40, -1] = 9.0 - apart, 9.0
    assert act(weights, np.zeros(N_INPUTS - 1)) == chosen


def test_equal_returns_keep_the_earlier_candidate_among_the_elite():
    candidates = np.arange(5)
    returns = np.array([3.0, 1.0, 2.0, 2.0 + 1e-12, 2.0 + 1e-6])
    assert list(elites(candidates, returns, 3)) == [0, 4, 2]
    assert list(elites(candidates, returns[:4], 2)) == [0, 2]   # floats alone say 3
