"""Reading bags back: the layout readers against mcap_ros2's decoder of the stored
definition, and the read through the index against the read front to back."""
from collections import Counter

import pytest
from mcap.records import Schema
from mcap.writer import Writer
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory

from c130_bringup.bags import rosbag2
from c130_bringup.bags.reader import LAYOUT_DECODERS, LAYOUTS, Bag, layout_of
from c130_bringup.bags.writer import BagWriter
from c130_fuel_sim import protocol

DIAGNOSTIC_ARRAY = protocol.TOPIC_TYPES[protocol.TRIAL_EVENTS]


def header(ns, frame):
    return {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000},
            "frame_id": frame}


# lengths chosen to move every alignment: empty strings and sequences, odd lengths
# before doubles (padding to 8) and before a byte followed by a string (padding to 4)
JOINT_STATES = [
    {"header": header(0, ""), "name": [], "position": [], "velocity": [], "effort": []},
    {"header": header(1_234_567_891_011, "trial 12 of run_7"), "name": ["V1", "V2x", "VLA3"],
     "position": [0.0, -1e300, 3.25], "velocity": [1.5], "effort": []},
    {"header": header(5, "t"), "name": ["a"], "position": [], "velocity": [],
     "effort": [2.0, 4.0]},
]
DIAGNOSTIC_ARRAYS = [
    {"header": header(0, ""), "status": []},
    {"header": header(7_500_000_000, "ab"), "status": [
        {"level": 2, "name": "trial", "message": "ended", "hardware_id": "c130_fuel",
         "values": [{"key": "trial", "value": "3"}, {"key": "scenario",
                                                   "value": "leak T2 + pump_failure T3"}]},
        {"level": 0, "name": "x", "message": "", "hardware_id": "", "values": []},
        {"level": 1, "name": "diagnosis", "message": "ünïcode", "hardware_id": "h",
         "values": [{"key": "", "value": ""}]}]},
]


def fields(value):
    """A decoded message as plain Python values (each decoder has classes of its own)."""
    if isinstance(value, (list, tuple)):
        return [fields(v) for v in value]
    slots = getattr(type(value), "__slots__", None) or getattr(value, "__dict__", None)
    if slots is None or isinstance(value, (str, bytes, int, float)):
        return value
    return {name: fields(getattr(value, name)) for name in slots if not name.startswith("_")}


@pytest.mark.parametrize("type_name, messages", [(protocol.JOINT_STATE, JOINT_STATES),
                                                 (DIAGNOSTIC_ARRAY, DIAGNOSTIC_ARRAYS)])
def test_a_layout_reader_decodes_what_the_stored_definition_decodes(type_name, messages):
    definition = rosbag2.message_definition(type_name)
    encode = serialize_dynamic(type_name, definition)[type_name]
    generic = DecoderFactory().decoder_for("cdr", Schema(
        id=1, name=type_name, encoding="ros2msg", data=definition.encode()))
    # each twice, and one of the same shape with another stamp and other values: the
    # second reading of a shape is by the shape remembered
    again = {**messages[1], "header": header(99_000_000_123, messages[1]["header"]["frame_id"])}
    if type_name == protocol.JOINT_STATE:
        again["position"] = [7.0, 8.5, -0.25]
    for message in [*messages, *messages, again]:
        data = encode(message)
        assert fields(LAYOUT_DECODERS[type_name](data)) == fields(generic(data))


@pytest.mark.parametrize("type_name", list(LAYOUTS))
def test_the_layouts_read_by_hand_are_the_standard_definitions(type_name):
    assert layout_of(rosbag2.message_definition(type_name)) == LAYOUTS[type_name]


def test_a_stored_definition_of_another_layout_is_decoded_by_that_definition(tmp_path):
    """A JointState whose stored definition adds a field is no longer the layout the
    hand reader knows: the bag's definition decodes it, the added field with it."""
    definition = rosbag2.message_definition(protocol.JOINT_STATE).replace(
        "float64[] effort\n", "float64[] effort\nstring note\n", 1)
    assert layout_of(definition) != LAYOUTS[protocol.JOINT_STATE]
    (tmp_path / "bag").mkdir()
    with open(tmp_path / "bag" / "bag_0.mcap", "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="test")
        schema_id = writer.register_schema(protocol.JOINT_STATE, "ros2msg", definition.encode())
        channel = writer.register_channel(protocol.LEVELS, "cdr", schema_id)
        encode = serialize_dynamic(protocol.JOINT_STATE, definition)[protocol.JOINT_STATE]
        writer.add_message(channel, log_time=1, publish_time=1,
                           data=encode({**JOINT_STATES[1], "note": "added"}))
        writer.finish()
    (message,) = [m.message for m in Bag(tmp_path / "bag").messages([protocol.LEVELS])]
    assert message.note == "added" and list(message.position) == [0.0, -1e300, 3.25]


def test_a_layout_reader_refuses_big_endian_cdr():
    data = bytearray(serialize_dynamic(DIAGNOSTIC_ARRAY, rosbag2.message_definition(
        DIAGNOSTIC_ARRAY))[DIAGNOSTIC_ARRAY](DIAGNOSTIC_ARRAYS[1]))
    data[1] = 0
    with pytest.raises(ValueError, match="not little-endian CDR"):
        LAYOUT_DECODERS[DIAGNOSTIC_ARRAY](bytes(data))


def test_the_index_leads_to_the_records_a_read_front_to_back_finds(tmp_path):
    # small chunks: many of them, some holding no wanted channel
    writer = BagWriter(tmp_path / "bag", {"condition": "c"}, chunk_size=512)
    encoders = {t: serialize_dynamic(t, rosbag2.message_definition(t))[t]
                for t in (protocol.JOINT_STATE, DIAGNOSTIC_ARRAY)}
    for topic in (protocol.TRUE_LEVELS, protocol.TRIAL_EVENTS, protocol.LEVELS):
        writer.add_channel(topic, protocol.TOPIC_TYPES[topic], rosbag2.writer_qos(topic))
    written = Counter()
    for step in range(300):
        topic = protocol.LEVELS if step < 100 else (
            protocol.TRIAL_EVENTS if step % 7 == 0 else protocol.TRUE_LEVELS)
        messages = DIAGNOSTIC_ARRAYS if topic == protocol.TRIAL_EVENTS else JOINT_STATES
        writer.write(topic, encoders[protocol.TOPIC_TYPES[topic]](
            messages[step % len(messages)]), log_time_ns=step)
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
