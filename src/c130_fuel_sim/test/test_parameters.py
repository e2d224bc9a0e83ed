"""What a parameter table says a value may be, in the words every refusal uses."""
import pytest

from c130_fuel_sim.parameters import Param, ParameterError


def test_a_single_value_is_an_integer_or_a_number_and_each_of_an_array_is_one_of_them():
    assert Param("hold", 1, "", bounds=(1, 10)).allowed() == "an integer in [1, 10]"
    assert Param("sigma", 0.0, "", bounds=(0.0, 1.0)).allowed() == "a number in [0.0, 1.0]"
    assert Param("holds", [1], "", bounds=(1, 10)).allowed() == "integers each in [1, 10]"
    assert Param("sigmas", [0.0], "", bounds=(0.0, 1.0)).allowed() == \
        "numbers each in [0.0, 1.0]"
    assert Param("mode", "a", "", choices=("a", "b")).allowed() == "one of 'a', 'b'"
    assert Param("modes", ["a"], "", choices=("a", "b")).allowed() == "each one of 'a', 'b'"


def test_a_refused_value_is_named_with_what_it_may_be():
    with pytest.raises(ParameterError) as refused:
        Param("hold", 1, "", bounds=(1, 10)).check(20)
    assert str(refused.value) == "parameter 'hold' is 20; it must be an integer in [1, 10]"
