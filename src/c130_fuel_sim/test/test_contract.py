"""Codecs of the topic contract: what is accepted, what is rejected and why."""
import math

import numpy as np
import pytest

from c130_fuel_sim import contract, model


def command(names=model.VALVES, positions=(1, 0, 1, 0, 0, 1)):
    return contract.valves_msg(contract.sim_time(3, 1.0), positions) if names is model.VALVES \
        else contract.channels_msg(contract.sim_time(3, 1.0), names, positions)


def test_valid_command_is_parsed():
    np.testing.assert_array_equal(contract.parse_valve_command(command()), [1, 0, 1, 0, 0, 1])


@pytest.mark.parametrize("msg, reason", [
    (command(names=("V1", "V2", "VLA", "VRA", "V3", "V5")), "names"),
    (command(names=model.VALVES[::-1]), "names"),
    (command(names=model.VALVES[:5], positions=(1, 0, 1, 0, 0)), "names"),
    (command(positions=(1, 0, math.nan, 0, 0, 1)), "non_finite"),
    (command(positions=(1, 0, math.inf, 0, 0, 1)), "non_finite"),
    (command(positions=(1, 0, 0.5, 0, 0, 1)), "not_binary"),
    (command(positions=(1, 0, -1, 0, 0, 1)), "not_binary"),
])
def test_malformed_commands_are_rejected_with_their_reason(msg, reason):
    with pytest.raises(contract.CommandRejected) as err:
        contract.parse_valve_command(msg)
    assert err.value.reason == reason


def test_wrong_length_is_its_own_reason():
    msg = command()
    msg.position = [1.0, 0.0]
    with pytest.raises(contract.CommandRejected) as err:
        contract.parse_valve_command(msg)
    assert err.value.reason == "length"


def test_sim_time_stamps_are_exact_integers():
    assert contract.stamp_ns(contract.sim_time(7, 1.0)) == 7_000_000_000
    stamp = contract.sim_time(3, 0.1)
    assert (stamp.sec, stamp.nanosec) == (0, 300_000_000)
    assert contract.stamp_ns(contract.sim_time(10**6, 0.1)) == 10**14


def test_leak_and_diagnosis_round_trip():
    leak = model.Leak(fault=4, leak_constant=6.5, onset_step=3)
    msg = contract.leak_msg(contract.sim_time(0, 1.0), leak, scenario_id=9)
    assert contract.parse_leak(contract.find_status(msg, contract.LEAK_STATUS)) == (leak, 9)
    diagnosis = contract.diagnosis_msg(contract.sim_time(0, 1.0), leak, effective_step=5,
                                       scenario_id=9)
    seen, scenario = contract.parse_leak(contract.find_status(diagnosis, "diagnosis"),
                                         step_key="effective_step")
    assert (seen.fault, seen.leak_constant, seen.onset_step, scenario) == (4, 6.5, 5, 9)


@pytest.mark.parametrize("change, match", [
    ({"fault": "9"}, "fault"), ({"leak_constant": "-1"}, "leak_constant"),
    ({"leak_constant": "inf"}, "finite"), ({"fault": "one"}, "invalid literal"),
])
def test_malformed_leak_messages_are_refused(change, match):
    msg = contract.leak_msg(contract.sim_time(0, 1.0), model.Leak(fault=1), 0)
    values = {**contract.find_status(msg, contract.LEAK_STATUS), **change}
    with pytest.raises(ValueError, match=match):
        contract.parse_leak(values)
    del values["scenario_id"]
    with pytest.raises(ValueError):
        contract.parse_leak(values)
