"""A bag whose writer died, continued in its next file (rosbag2's split layout), and a
trial that ran twice in it: read back whole by our reader and by rosbags, without a graph;
and a condition's bags after its trials grew, in the order of their trials."""
from collections import Counter

import yaml
from rosbags.rosbag2 import Reader

from c130_bringup.bags import rosbag2
from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import condition_bags, extent, more_trials_bag, recorded_trials
from c130_bringup.bags.writer import BagWriter
from c130_fuel_sim import cdr, messages, model, protocol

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


def test_a_grown_conditions_bags_are_in_trial_order_and_continue_after_all_of_them(tmp_path):
    """Grown 4 -> 10 -> 12: by name bag_from10 comes before bag_from4. What a third run
    continues after is the newest of every bag's, not of the first bag's."""
    for first, number, start, steps in ((0, 0, 0, 3), (4, 4, 30, 5), (10, 10, 60, 2)):
        writer = BagWriter(more_trials_bag(tmp_path, first), {"condition": "c"})
        open_channels(writer)
        write_trial(writer, number, start, steps)
        writer.finish()
    (tmp_path / "bag.partial").mkdir()  # a rewrite cut short: not one of its bags
    bags = condition_bags(tmp_path)
    assert [p.name for p in bags] == ["bag", "bag_from4", "bag_from10"]
    assert [t.number for p in bags for t in recorded_trials(Bag(p))] == [0, 4, 10]
    # trial 10's last state at second 60 + 2, its scenario id its start, 60
    assert extent(map(Bag, bags)) == (62 * SECOND, 60)
    assert extent([Bag(bags[0])]) == (3 * SECOND, 0)
