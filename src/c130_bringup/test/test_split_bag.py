"""A bag whose writer died, continued in its next file (rosbag2's split layout), and a
trial that ran twice in it: read back whole by our reader and by rosbags, without a graph."""
from collections import Counter

import yaml
from rosbags.rosbag2 import Reader

from c130_bringup.bags import cdr, rosbag2
from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.bags.writer import BagWriter
from c130_fuel_sim import messages, model, protocol

SECOND = 1_000_000_000


def open_channels(writer: BagWriter) -> None:
    for topic in (protocol.TRIAL_EVENTS, protocol.TRUE_LEVELS):
        writer.add_channel(topic, protocol.TOPIC_TYPES[topic], rosbag2.writer_qos(topic))


def write_trial(writer: BagWriter, number: int, start: int, steps: int, end: bool = True):
    """Trial ``number`` from sim second ``start``: its start event, its true levels (the
    step as every level), its end event."""
    fields = {"run": "r", "trial": number, "seed": number, "scenario": "leak T1",
              "scenario_id": start, "steps": steps, "missed_deadlines": 0}
    writer.write(protocol.TRIAL_EVENTS, cdr.encode_diagnostic_array(messages.status_array(
        start * SECOND, protocol.TRIAL_STATUS, protocol.TRIAL_STARTED, fields)))
    for k in range(steps + 1 if end else steps):
        writer.write(protocol.TRUE_LEVELS, cdr.encode_channels(
            (start + k) * SECOND, model.TANKS, [float(start + k)] * 6,
            protocol.trial_frame(number, "r", start * SECOND)))
    if end:
        writer.write(protocol.TRIAL_EVENTS, cdr.encode_diagnostic_array(messages.status_array(
            (start + steps) * SECOND, protocol.TRIAL_STATUS, protocol.TRIAL_ENDED,
            {**fields, "outcome": "completed"})))


def test_a_bag_whose_writer_died_goes_on_in_its_next_file_and_reads_whole(tmp_path):
    bag = tmp_path / "bag"
    first = BagWriter(bag, {"condition": "c"}, chunk_size=1024)
    open_channels(first)
    write_trial(first, 0, 0, 30)
    first.flush()  # the recorder flushes at every trial end
    write_trial(first, 1, 31, 40, end=False)  # under way (its chunks fill) when killed:
    first.stream.close()  # no summary, no footer
    torn = bag / "bag_0.mcap"
    torn.write_bytes(torn.read_bytes()[:-7])  # and the last record torn
    assert not Bag(bag).complete

    second = BagWriter(bag, {"condition": "c"}, chunk_size=1024, continue_bag=True)
    open_channels(second)
    write_trial(second, 1, 100, 20)  # the trial in flight, run again
    write_trial(second, 2, 121, 25)
    second.finish()

    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == ["bag_0.mcap", "bag_1.mcap"]
    read = Bag(bag)
    ours = Counter(m.topic for m in read.raw_messages())
    assert read.complete  # the dead writer's file was made whole
    with Reader(bag) as reader:
        theirs = Counter(connection.topic for connection, _, _ in reader.messages())
        assert reader.message_count == sum(ours.values())
    assert theirs == ours == {t["topic_metadata"]["name"]: t["message_count"]
                              for t in info["topics_with_message_count"]}
    assert sum(f["message_count"] for f in info["files"]) == info["message_count"]

    trials = recorded_trials(read)
    assert [(t.number, t.attempts, t.ended_count, len(t.true_levels)) for t in trials] == \
        [(0, 1, 1, 31), (1, 2, 1, 21), (2, 1, 1, 26)]
    assert trials[1].true_levels[0, 0] == 100.0  # its latest start, not the one cut short


def test_a_continued_bag_keeps_each_topics_offered_qos_in_every_file(tmp_path):
    """rosbags takes a topic's messages from a file only when the file's channel offers
    the QoS metadata.yaml records: a replacement recorder that saw other publishers
    must not record other QoS for the same topic."""
    bag = tmp_path / "bag"
    first = BagWriter(bag, chunk_size=1024)
    first.add_channel(protocol.DIAGNOSTICS, protocol.TOPIC_TYPES[protocol.DIAGNOSTICS],
                      rosbag2.writer_qos(protocol.DIAGNOSTICS))
    first.finish()
    second = BagWriter(bag, chunk_size=1024, continue_bag=True)
    other = [{**rosbag2.writer_qos(protocol.DIAGNOSTICS)[0], "durability": "volatile"}]
    second.add_channel(protocol.DIAGNOSTICS, protocol.TOPIC_TYPES[protocol.DIAGNOSTICS], other)
    assert second.topics[protocol.DIAGNOSTICS]["offered_qos_profiles"] == \
        rosbag2.writer_qos(protocol.DIAGNOSTICS)
