"""Codecs of the topic contract: what is accepted, what is rejected and why."""
import math

import numpy as np
import pytest

from c130_fuel_sim import contract, faults, model, protocol


def command(names=model.VALVES, positions=(1, 0, 1, 0, 0, 1)):
    return contract.valves_msg(contract.sim_time(3, 1.0), positions) if names is model.VALVES \
        else contract.channels_msg(contract.sim_time(3, 1.0), names, positions)


def test_valid_command_is_parsed():
    np.testing.assert_array_equal(protocol.parse_valve_command(command()), [1, 0, 1, 0, 0, 1])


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
    with pytest.raises(protocol.CommandRejected) as err:
        protocol.parse_valve_command(msg)
    assert err.value.reason == reason


def test_wrong_length_is_its_own_reason():
    msg = command()
    msg.position = [1.0, 0.0]
    with pytest.raises(protocol.CommandRejected) as err:
        protocol.parse_valve_command(msg)
    assert err.value.reason == "length"


def test_sim_time_stamps_are_exact_integers():
    assert protocol.stamp_ns(contract.sim_time(7, 1.0)) == 7_000_000_000
    stamp = contract.sim_time(3, 0.1)
    assert (stamp.sec, stamp.nanosec) == (0, 300_000_000)
    assert protocol.stamp_ns(contract.sim_time(10**6, 0.1)) == 10**14


def test_leak_and_diagnosis_round_trip():
    truth = model.parse("leak TRA F=6.5 onset=3 + valve_stuck_open V1")
    msg = contract.leak_msg(0, truth, scenario_id=9)
    values = protocol.find_status(msg, protocol.LEAK_STATUS)
    assert protocol.parse_leak(values) == (truth, 9)
    # the paper's fields describe the first leak, for readers written for leaks
    assert (values["fault"], values["tank"], values["leak_constant"], values["onset_step"]) \
        == ("4", "TRA", "6.5", "3")
    told = truth.delayed(2)
    diagnosis = contract.diagnosis_msg(0, told, scenario_id=9)
    assert protocol.parse_diagnosis(diagnosis) == (told, 9)
    assert str(told) == "leak TRA F=6.5 onset=5 + valve_stuck_open V1 onset=2"
    assert protocol.find_status(diagnosis, "diagnosis")["effective_step"] == "5"


def test_an_announcement_of_an_earlier_version_reads_as_the_paper_fault():
    """Bags and nodes of earlier versions announced a leak by its number alone."""
    old = {"": "leak in T3", "fault": "5", "tank": "T3", "leak_constant": "16.0",
           "effective_step": "4", "scenario_id": "2"}
    assert protocol.parse_leak(old, step_key="effective_step") \
        == (model.parse("leak T3 F=16 onset=4"), 2)


@pytest.mark.parametrize("change, match", [
    ({"scenario": "leak V1"}, "leak takes a tank"), ({"scenario": "lek T1"}, "unknown kind"),
    ({"scenario": "leak T1 F=-1"}, "out of range"),
    ({"scenario": "leak T1 + leak T1 F=2"}, "two faults on tank T1"),
])
def test_malformed_leak_messages_are_refused(change, match):
    msg = contract.leak_msg(0, model.parse("leak T1"), 0)
    values = {**protocol.find_status(msg, protocol.LEAK_STATUS), **change}
    with pytest.raises(ValueError, match=match):
        protocol.parse_leak(values)
    del values["scenario_id"]
    with pytest.raises(ValueError):
        protocol.parse_leak(values)


@pytest.mark.parametrize("change, match", [
    ({"fault": "9"}, "paper's fault numbers are 0"), ({"leak_constant": "-1"}, "out of range"),
    ({"leak_constant": "inf"}, "out of range"), ({"fault": "one"}, "invalid literal"),
])
def test_malformed_announcements_of_an_earlier_version_are_refused(change, match):
    values = {"fault": "1", "tank": "T1", "leak_constant": "8.0", "onset_step": "0",
              "scenario_id": "0", **change}
    with pytest.raises(ValueError, match=match):
        protocol.parse_leak(values)


def test_a_step_that_waits_goes_by_the_verdict_on_its_own_measurement():
    """Verdicts at the start and on steps 0 and 1 (the leak found on step 1): step 1 goes
    by the verdict on step 0, or, waiting, on step 1 itself; waiting, step 2 has no
    diagnosis until the verdict on step 2 comes. An oracle's holds either way."""
    none, leak = faults.parse("none"), faults.parse("leak T1")
    said = [(-1, none), (0, none), (1, leak)]
    assert [protocol.applicable(said, k) for k in (0, 1, 2)] == [none, none, leak]
    assert [protocol.applicable(said, k, wait=True) for k in (0, 1, 2)] == [none, leak, None]
    assert protocol.applicable(said[:2], 1, wait=True) is None
    assert protocol.applicable([(None, leak)], 0, wait=True) == leak


def test_a_trial_run_again_goes_by_its_own_verdicts_not_its_earlier_starts():
    """A diagnoser's verdicts for a scenario, then the same scenario's trial started again
    (a node died): from the rerun's start verdict on, only the rerun's count, so a
    controller at step 2 waits for the rerun's verdict on step 1 instead of taking the
    earlier start's."""
    none, leak = faults.parse("none"), faults.parse("leak T1")
    diagnoses: dict = {}
    for decided, told in [(-1, none), (0, none), (1, leak), (2, leak)]:
        protocol.add_diagnosis(diagnoses, 3, decided, told)
    assert protocol.applicable(diagnoses[3], 2) == leak
    protocol.add_diagnosis(diagnoses, 3, -1, none)   # the rerun's start
    protocol.add_diagnosis(diagnoses, 3, 0, none)
    assert diagnoses == {3: [(-1, none), (0, none)]}
    assert protocol.applicable(diagnoses[3], 1) == none
    assert protocol.applicable(diagnoses[3], 2) is None  # its verdict on step 1 is to come
    protocol.add_diagnosis(diagnoses, 2, -1, leak)   # an earlier scenario's: dropped
    protocol.add_diagnosis(diagnoses, 4, None, leak)  # the next scenario's (an oracle's)
    assert diagnoses == {4: [(None, leak)]}
