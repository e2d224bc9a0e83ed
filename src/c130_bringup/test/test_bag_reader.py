"""Reading bags back: a definition the codec does not know decoded by the bag's own, and
the read through the index against the read front to back."""
import struct
from collections import Counter

import pytest
from mcap.writer import Writer

from c130_bringup.bags import rosbag2
from c130_bringup.bags.reader import Bag
from c130_bringup.bags.writer import BagWriter
from c130_fuel_sim import cdr, messages, protocol

JOINT_STATES = [messages.channels(0, [], []),
                messages.channels(1_234_567_891_011, ["V1", "V2x", "VLA3"], [0.0, -1e300, 3.25],
                                  "trial 12 of run_7"),
                messages.channels(5, ["a"], [], "t")]
DIAGNOSTIC_ARRAYS = [messages.status_array(0, "", "", {}),
                     messages.status_array(7_500_000_000, "trial", "ended",
                                           {"trial": 3, "scenario": "leak T2"}, messages.ERROR)]


def test_a_stored_definition_of_another_layout_is_decoded_by_that_definition(tmp_path):
    """A JointState whose stored definition adds a field is no longer the layout the
    hand reader knows: the bag's definition decodes it, the added field with it."""
    definition = rosbag2.message_definition(protocol.JOINT_STATE).replace(
        "float64[] effort\n", "float64[] effort\nstring note\n", 1)
    assert cdr.layout_of(definition) != cdr.LAYOUTS[protocol.JOINT_STATE]
    (tmp_path / "bag").mkdir()
    with open(tmp_path / "bag" / "bag_0.mcap", "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="test")
        schema_id = writer.register_schema(protocol.JOINT_STATE, "ros2msg", definition.encode())
        channel = writer.register_channel(protocol.LEVELS, "cdr", schema_id)
        # the standard bytes (they end aligned to 4: the empty effort's count), then the note
        data = cdr.encode_joint_state(JOINT_STATES[1]) + struct.pack("<I", 6) + b"added\0"
        writer.add_message(channel, log_time=1, publish_time=1, data=data)
        writer.finish()
    (message,) = [m.message for m in Bag(tmp_path / "bag").messages([protocol.LEVELS])]
    assert message.note == "added" and list(message.position) == [0.0, -1e300, 3.25]


def test_the_index_leads_to_the_records_a_read_front_to_back_finds(tmp_path):
    # small chunks: many of them, some holding no wanted channel
    writer = BagWriter(tmp_path / "bag", {"condition": "c"}, chunk_size=512)
    for topic in (protocol.TRUE_LEVELS, protocol.TRIAL_EVENTS, protocol.LEVELS):
        writer.add_channel(topic, protocol.TOPIC_TYPES[topic], rosbag2.writer_qos(topic))
    written = Counter()
    for step in range(300):
        topic = protocol.LEVELS if step < 100 else (
            protocol.TRIAL_EVENTS if step % 7 == 0 else protocol.TRUE_LEVELS)
        found = DIAGNOSTIC_ARRAYS if topic == protocol.TRIAL_EVENTS else JOINT_STATES
        writer.write(topic, cdr.encode(protocol.TOPIC_TYPES[topic], found[step % len(found)]),
                     log_time_ns=step)
        written[topic] += 1
    writer.finish()

    def never(index, path, topics):
        raise AssertionError("a finished file was read front to back")
    for topics in (None, [protocol.TRIAL_EVENTS], [protocol.TRUE_LEVELS, protocol.LEVELS]):
        indexed, streamed = Bag(tmp_path / "bag"), Bag(tmp_path / "bag")
        indexed._streamed = never
        through_index = list(indexed.raw_messages(topics))
        front_to_back = list(streamed._streamed(0, streamed.path, topics))
        assert through_index == front_to_back
        assert Counter(m.topic for m in through_index) == \
            {t: n for t, n in written.items() if topics is None or t in topics}
        assert [m.log_time_ns for m in through_index] == sorted(
            m.log_time_ns for m in through_index)  # file order
        assert indexed.complete and indexed.metadata == streamed.metadata


@pytest.mark.parametrize("written", [b"", b"\x89MCAP0\r\n", b"\x89MCAP0\r\n\x01\x02"])
def test_a_file_just_begun_reads_as_an_unfinished_bag_with_nothing_in_it(tmp_path, written):
    """A recorder that has opened its file and written less than a footer's worth: a
    reader polling the bag (a test waiting for the first step) finds no message and an
    unfinished bag, instead of an error seeking before the file's start."""
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "bag_0.mcap").write_bytes(written)
    bag = Bag(tmp_path / "bag")
    assert list(bag.raw_messages()) == [] and not bag.complete
