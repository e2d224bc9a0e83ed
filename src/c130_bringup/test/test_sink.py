"""When the recorder's sink holds a trial whole (the chunk finished, the graph told): its
end, its final state on every plant stream and the answers to the last command it took,
which come from other writers and may come after the end."""
from __future__ import annotations

from c130_bringup.bags.sink import ANSWER_TOPICS, PLANT_STATE_TOPICS, BagSink
from c130_bringup.bags.writer import BagWriter
from c130_fuel_sim import cdr, messages, protocol

START_NS, END_NS = 1_000_000_000, 3_000_000_000
LAST_COMMAND_NS = 2_000_000_000  # the measurement before the final state


def event(stamp_ns: int, what: str, **values) -> bytes:
    return cdr.encode_diagnostic_array(messages.status_array(
        stamp_ns, protocol.TRIAL_STATUS, what, {"trial": 0, **values}))


def answer(topic: str, stamp_ns: int) -> tuple[str, bytes]:
    return topic, cdr.encode_channels(stamp_ns, ["x"], [0.0], "mpc")


def sink_in_trial(tmp_path, answered: tuple[str, ...]) -> BagSink:
    """A sink that has the trial's start, every answer on ``answered`` but the last
    command's, its end and its final states."""
    sink = BagSink(BagWriter(tmp_path), lambda topic: ([], ""))
    assert not sink.put(protocol.TRIAL_EVENTS, event(START_NS, protocol.TRIAL_STARTED))
    for topic in answered:
        assert not sink.put(*answer(topic, START_NS))
    assert not sink.put(protocol.TRIAL_EVENTS, event(
        END_NS, protocol.TRIAL_ENDED, outcome="completed",
        last_command_after_ns=LAST_COMMAND_NS - START_NS))
    whole = [sink.put(topic, cdr.encode_channels(END_NS, ["x"], [0.0])) for topic in
             PLANT_STATE_TOPICS]
    assert not any(whole[:-1])
    return sink if not whole[-1] else None


def test_a_trial_is_not_whole_until_its_last_commands_decision_is_in(tmp_path):
    sink = sink_in_trial(tmp_path, ANSWER_TOPICS)
    assert sink is not None and sink.flushed_ns == -1
    assert not sink.put(*answer(protocol.VALVE_CMD, LAST_COMMAND_NS))
    assert not sink.put(*answer(protocol.APPLIED, LAST_COMMAND_NS))
    assert sink.put(*answer(protocol.DECISIONS, LAST_COMMAND_NS))
    assert sink.flushed_ns == END_NS


def test_a_bag_without_decisions_waits_for_none(tmp_path):
    """A controller of the user's writes no decisions: its trial is whole without."""
    sink = sink_in_trial(tmp_path, (protocol.VALVE_CMD, protocol.APPLIED))
    assert not sink.put(*answer(protocol.VALVE_CMD, LAST_COMMAND_NS))
    assert sink.put(*answer(protocol.APPLIED, LAST_COMMAND_NS))


def test_the_command_and_its_record_are_waited_for_though_none_came_before_the_end(tmp_path):
    """Topics come in no fixed order: a short trial's commands and records may all come
    after its end and final states."""
    sink = sink_in_trial(tmp_path, ())
    assert sink is not None
    assert not sink.put(*answer(protocol.APPLIED, LAST_COMMAND_NS))
    assert sink.put(*answer(protocol.VALVE_CMD, LAST_COMMAND_NS))


def test_a_trial_whose_answers_never_come_is_whole_at_the_next_start_or_when_overdue(
        tmp_path):
    for finish in ("next_start", "overdue"):
        sink = sink_in_trial(tmp_path / finish, ANSWER_TOPICS)
        if finish == "next_start":
            assert sink.put(protocol.TRIAL_EVENTS, event(END_NS + 1, protocol.TRIAL_STARTED))
        else:
            assert sink.flush_overdue()
        assert sink.flushed_ns == END_NS
