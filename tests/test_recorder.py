"""The recorder under signals, and replay of what it wrote."""
from __future__ import annotations

import signal
import time

import numpy as np
import pytest
import yaml
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState

from c130_bringup.bags.reader import Bag
from c130_bringup.bags.recorder_node import PARAMETERS as RECORDER_PARAMETERS, RecorderNode
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.graph.processes import wait_for
from c130_bringup.graph.trial_client import TrialClient, TrialError
from c130_fuel_sim import contract, model, protocol
from graph_helpers import Collector, Commander, Publisher


def record_trials(launch, session, bag, trials):
    recorder = launch("c130_bringup", "recorder", {"bag": str(bag), "chunk_size": 4096})
    others = [launch("c130_fuel_sim", "plant", {"autostart": False}),
              launch("c130_fuel_sim", "fault_injector", {"draw": "sequential",
                                                         "faults": [1, 2, 3]}),
              launch("c130_ftc_controllers", "mpc")]
    client = session.add(TrialClient)
    client.wait_ready()
    assert wait_for(lambda: client.count_publishers(protocol.VALVE_CMD) > 0, 20.0)
    assert wait_for(lambda: all(any(i.node_name == "recorder" for i in
                                    client.get_subscriptions_info_by_topic(t))
                                for t in contract.TOPICS), 20.0)
    for _ in range(trials):
        client.wait_trial_end(int(client.start_trial()["trial"]), 60.0)
    return recorder, client, others


def recorded_count(bag, topic):
    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return next((t["message_count"] for t in metadata["topics_with_message_count"]
                 if t["topic_metadata"]["name"] == topic), 0)


def ended_trials(bag):
    return [trial.number for trial in recorded_trials(Bag(bag)) if trial.ended]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_finish_the_bag(launch, session, tmp_path, sig):
    bag = tmp_path / "bag"
    recorder, client, _ = record_trials(launch, session, bag, 2)
    assert wait_for(lambda: len(ended_trials(bag)) == 2, 10.0)
    recorder.proc.send_signal(sig)
    assert recorder.proc.wait(timeout=20) == 0
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    steps = sum(len(client.trial_levels(t)) for t in (0, 1))
    read = Bag(bag)
    in_file = len(list(read.messages([protocol.TRUE_LEVELS])))
    assert (counts[protocol.TRUE_LEVELS], in_file, read.complete) == (steps, steps, True), \
        recorder.output()


class StopsInTrial2(Commander):
    """Answers every measurement all open, except from step 3 of trial 2 on: that trial
    stays in flight (the plant waits for an answer that never comes)."""

    def __init__(self, **kwargs):
        super().__init__(lambda measured, k: model.ACTIONS[63], **kwargs)
        self.answered_in_2 = 0

    def _on_levels(self, msg):
        if protocol.trial_of(msg) == ("", 2):
            if self.answered_in_2 >= 3:
                return
            self.answered_in_2 += 1
        super()._on_levels(msg)


@pytest.mark.parametrize("chunk_size", [256 * 1024, 1024])
def test_after_sigkill_the_bag_reads_up_to_the_last_finished_trial(launch, session, tmp_path,
                                                                   chunk_size):
    """Killed while trial 2 is in flight: the recorder has acknowledged commands of it
    (and has its start and first states), none of it finished. With the default chunk
    size only trial ends write the file, so at most what of trial 2 came before trial 1's
    last state is in it; with 1 KiB chunks part of it is. Either way trials 0 and 1 read
    whole, and trial 2, if at all, as unfinished."""
    bag = tmp_path / "bag"
    recorder = launch("c130_bringup", "recorder", {"bag": str(bag), "chunk_size": chunk_size})
    launch("c130_fuel_sim", "plant", {"autostart": False, "command_timeout": 60.0})
    launch("c130_fuel_sim", "fault_injector", {"draw": "sequential", "faults": [1, 2, 3]})
    commander = session.add(StopsInTrial2)
    client = session.add(TrialClient)
    client.wait_ready()
    assert wait_for(lambda: all(any(i.node_name == "recorder" for i in
                                    client.get_subscriptions_info_by_topic(t))
                                for t in contract.TOPICS), 20.0)
    assert wait_for(lambda: client.recorder_matches(protocol.VALVE_CMD) > 0
                    and client.command_publishers() > 0, 20.0)
    for _ in range(2):
        client.wait_trial_end(int(client.start_trial()["trial"]), 60.0)
    last_end = int(client.event(protocol.TRIAL_ENDED, 1)["stamp_ns"])
    client.start_trial()
    assert wait_for(lambda: commander.answered_in_2 == 3 and len(client.trial_levels(2)) == 4,
                    20.0)
    assert wait_for(lambda: client.recorder_flushed_ns() == last_end, 20.0)
    assert commander.pub.wait_for_all_acked(Duration(seconds=20)), "in flight, not yet sent"
    if chunk_size == 1024:  # a chunk of trial 2 is written before the kill
        assert wait_for(lambda: len(recorded_trials(Bag(bag))) == 3, 20.0)
    recorder.proc.send_signal(signal.SIGKILL)
    recorder.proc.wait()

    read = Bag(bag)
    trials = recorded_trials(read)
    assert not read.complete
    assert [t.number for t in trials if t.ended] == [0, 1]
    for trial in trials[:2]:
        np.testing.assert_array_equal(trial.true_levels, client.trial_levels(trial.number))
    unfinished = trials[2:]
    assert all(t.ended is None for t in unfinished)
    for trial in unfinished:  # what of it made a chunk: its first states, in order
        np.testing.assert_array_equal(trial.true_levels,
                                      client.trial_levels(2)[:len(trial.true_levels)])
    # with 1 KiB chunks trial 2 made a chunk before the kill; with the default size only
    # trial 1's flush can have carried any of it (the first states of trial 2 that reached
    # the recorder before the last of trial 1's, topics arriving in no fixed order)
    assert [t.number for t in unfinished] == [2] if chunk_size == 1024 else \
        [t.number for t in unfinished] in ([], [2])


def test_a_new_recorder_refuses_a_directory_holding_a_bag(launch, tmp_path):
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "metadata.yaml").write_text("{}")
    node = launch("c130_bringup", "recorder", {"bag": str(tmp_path / "bag")})
    assert wait_for(lambda: node.poll() is not None, 20.0)
    assert node.poll() == 2 and "a bag is already there" in node.output()


def test_replay_republishes_the_recorded_values(launch, session, tmp_path, domain_id):
    bag = tmp_path / "bag"
    recorder, client, others = record_trials(launch, session, bag, 1)
    for node in [recorder, *others]:
        node.stop()  # nothing but the replay publishes now
    recorded = [m.message for m in Bag(bag).messages([protocol.TRUE_LEVELS])]
    listener = session.add(Collector, topics=(protocol.TRUE_LEVELS,))
    heard = listener.messages[protocol.TRUE_LEVELS]
    before = len(heard)
    replay = launch("c130_bringup", "replay", extra_args=[str(bag), "--rate", "0",
                                                         "--wait-for-subscribers", "20",
                                                         "--topics", protocol.TRUE_LEVELS])
    assert wait_for(lambda: replay.poll() is not None, 30.0) and replay.poll() == 0
    assert wait_for(lambda: len(heard) >= before + len(recorded), 10.0)
    replayed = heard[-len(recorded):]
    np.testing.assert_array_equal([m.position for m in replayed],
                                  [m.position for m in recorded])
    assert [protocol.stamp_ns(m.header.stamp) for m in replayed] == \
        [protocol.stamp_ns(m.header.stamp) for m in recorded]
    assert list(replayed[0].name) == list(model.TANKS)


def test_a_next_bag_set_while_recording_takes_what_follows_and_late_ones_go_back(
        launch, session, tmp_path):
    first, second = tmp_path / "first", tmp_path / "second"
    recorder, client, _ = record_trials(launch, session, first, 1)
    ended = client.event(protocol.TRIAL_ENDED, 0)
    last_ns = int(ended["stamp_ns"])
    assert wait_for(lambda: client.recorder_flushed_ns() == last_ns, 10.0)
    with pytest.raises(TrialError, match="a bag is already there"):
        client.set_remote_parameters("recorder", {"bag": str(first)}, RECORDER_PARAMETERS)
    client.set_remote_parameters("recorder", {"bag": str(second), "custom_data": ["run=second"]},
                          RECORDER_PARAMETERS)
    assert wait_for(lambda: client.recorder_bag() == str(second), 5.0)
    late = session.add(Publisher)
    late_pub = late.create_publisher(JointState, protocol.DECISIONS, contract.STREAM_QOS)
    matched = client.recorder_matches(protocol.DECISIONS)
    assert wait_for(lambda: client.recorder_matches(protocol.DECISIONS) > matched, 20.0)
    step_ns = last_ns - round(float(ended["dt"]) * 1e9)
    # a decision of the first bag's last step, arriving after the switch
    late_pub.publish(contract.channels_msg(contract.time_of(step_ns), protocol.DECISION_CHANNELS,
                                           [63.0, 0.0, 0.0], "late"))
    client.wait_trial_end(int(client.start_trial()["trial"]), 60.0)
    # the first bag is finished once the second has a trial whole
    assert wait_for(lambda: _finished(first), 20.0)
    recorder.stop()
    assert _finished(first) and _finished(second)
    old, new = Bag(first), Bag(second)
    assert ended_trials(first) == [0] and ended_trials(second) == [1]
    late_ones = [m for m in old.messages([protocol.DECISIONS])
                 if m.message.header.frame_id == "late"]
    assert [protocol.stamp_ns(m.message.header.stamp) for m in late_ones] == [step_ns]
    assert not [m for m in new.messages([protocol.DECISIONS])
                if m.message.header.frame_id == "late"]
    assert new.metadata["c130_condition"] == {"run": "second"}


def _finished(bag) -> bool:
    read = Bag(bag)
    list(read.raw_messages())
    return read.complete


def test_draining_waits_out_its_quiet_period_only_while_another_node_still_writes(
        session, tmp_path):
    """A graph stops the recorder last, each node having had what it sent acknowledged:
    with no writer left nothing more can come, and the recorder stops at once."""
    recorder = session.add(RecorderNode, parameter_overrides=[
        Parameter("bag", value=str(tmp_path / "bag"))])
    try:
        started = time.monotonic()
        recorder.drain(time.sleep, quiet=30.0)  # (the session spins it)
        assert time.monotonic() - started < 15.0
        session.add(Publisher)
        assert wait_for(recorder.writers_left, 20.0)
        started = time.monotonic()
        recorder.drain(time.sleep, quiet=1.0)
        assert time.monotonic() - started >= 1.0
    finally:
        recorder.finish()
