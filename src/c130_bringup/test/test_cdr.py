"""The project's CDR codec against two independent implementations on every layout it has:
rosbags' serializer and deserializer, and mcap_ros2's decoder of the definition a bag
stores (what Foxglove and ``ros2 bag`` users read our bags with); and against the bytes
the middleware itself writes (rclpy's ``serialize_message``)."""
import numpy as np
import pytest
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_typestore

from c130_bringup.bags import rosbag2
from c130_fuel_sim import cdr, fuel_system, messages

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types


def time(ns):
    return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def header(ns, frame):
    return T["std_msgs/msg/Header"](stamp=time(ns), frame_id=frame)


def joint_state(ns, frame, names, position, velocity=(), effort=()):
    return T[cdr.JOINT_STATE](header=header(ns, frame), name=list(names),
                              position=np.array(position, dtype=float),
                              velocity=np.array(velocity, dtype=float),
                              effort=np.array(effort, dtype=float))


def status(level, name, message, hardware_id, values):
    return T["diagnostic_msgs/msg/DiagnosticStatus"](
        level=level, name=name, message=message, hardware_id=hardware_id,
        values=[T["diagnostic_msgs/msg/KeyValue"](key=k, value=v) for k, v in values])


# lengths chosen to move every alignment: empty strings and sequences, odd lengths before
# doubles (padding to 8) and before a byte followed by a string (padding to 4)
JOINT_STATES = [
    joint_state(0, "", [], []),
    joint_state(1_234_567_891_011, "trial 12 of run_7", ["V1", "V2x", "VLA3"],
                [0.0, -1e300, 3.25], velocity=[1.5]),
    joint_state(5, "t", ["a"], [], effort=[2.0, 4.0]),
    joint_state(3_500_000_000, "trial 2 of x #3500000000", ["T1", "T2", "TLA", "TRA", "T3", "T4"],
                [1, 2, 3, 4, 5, 6.5]),
]
DIAGNOSTIC_ARRAYS = [
    T[cdr.DIAGNOSTIC_ARRAY](header=header(0, ""), status=[]),
    T[cdr.DIAGNOSTIC_ARRAY](header=header(7_500_000_000, "ab"), status=[
        status(2, "trial", "ended", "c130_fuel", [("trial", "3"),
                                                  ("scenario", "leak T2 + pump_failure T3")]),
        status(0, "x", "", "", []),
        status(1, "diagnosis", "ünïcode", "h", [("", "")])]),
]
CLOCKS = [T[cdr.CLOCK](clock=time(ns)) for ns in (0, 1, 4_000_000_007, 2**31 * 10**9 - 1)]
EVERY = [(cdr.JOINT_STATE, m) for m in JOINT_STATES] + \
    [(cdr.DIAGNOSTIC_ARRAY, m) for m in DIAGNOSTIC_ARRAYS] + [(cdr.CLOCK, m) for m in CLOCKS]


def plain(value):
    """A decoded message as plain Python values (each implementation has its classes)."""
    if isinstance(value, (list, tuple, np.ndarray)):
        return [plain(v) for v in value]
    if isinstance(value, (str, bytes, int, float, np.number)):
        return value.item() if isinstance(value, np.number) else value
    names = getattr(type(value), "__slots__", None) or getattr(value, "__dataclass_fields__",
                                                                None) or vars(value)
    return {name: plain(getattr(value, name)) for name in names  # fields, not constants
            if not name.startswith("_") and not name.isupper()}


def mcap_decoder(type_name):
    return DecoderFactory().decoder_for("cdr", Schema(
        id=1, name=type_name, encoding="ros2msg",
        data=rosbag2.message_definition(type_name).encode()))


@pytest.mark.parametrize(("type_name", "message"), EVERY)
def test_the_codec_writes_the_bytes_rosbags_writes(type_name, message):
    assert cdr.encode(type_name, message) == bytes(STORE.serialize_cdr(message, type_name))


@pytest.mark.parametrize(("type_name", "message"), EVERY)
def test_the_codec_reads_what_rosbags_and_mcap_ros2_read(type_name, message):
    data = bytes(STORE.serialize_cdr(message, type_name))
    ours = plain(cdr.decoders()[type_name](data))
    assert ours == plain(STORE.deserialize_cdr(data, type_name))
    assert ours == plain(mcap_decoder(type_name)(data))


def test_a_joint_state_of_a_shape_read_before_is_read_by_the_shape_remembered():
    """The second reading of a shape (the same frame, names and lengths) takes the fast
    path; it must still read the new stamp and positions."""
    decode = cdr.JointStateDecoder()
    first = joint_state(10, "trial 1", ["a", "b"], [1.0, 2.0])
    again = joint_state(99_000_000_123, "trial 1", ["a", "b"], [7.0, -8.5])
    for message in (first, first, again, again):
        data = bytes(STORE.serialize_cdr(message, cdr.JOINT_STATE))
        assert plain(decode(data)) == plain(STORE.deserialize_cdr(data, cdr.JOINT_STATE))
    assert len(decode.shapes) == 1  # the same shape, once


def test_the_channels_encoder_writes_what_the_record_encoder_writes():
    """Every frame length (each alignment of what follows the header), channel sets
    whose names end at every alignment, and a layout written before (it is kept) used
    again under another alignment."""
    cases = [(0, "", [], []), (5, "t", ["a"], [1.5]),
             (1_234_567_891_011, "trial 12 of run_7", ["V1", "V2x", "VLA3"],
              [0.0, -1e300, 3.25])]
    cases += [(ns, "f" * length, list(names), [float(i) for i in range(count)])
              for length in range(9) for ns in (0, 4_000_000_007)
              for names in (fuel_system.TANKS, fuel_system.VALVES, ("imbalance",), ())
              for count in {len(names), 0, 1}]
    for _ in range(2):
        for ns, frame, names, values in cases:
            assert cdr.encode_channels(ns, names, values, frame) == \
                cdr.encode_joint_state(messages.channels(ns, names, values, frame))
    assert cdr.encode_clock_at(4_000_000_007) == cdr.encode(cdr.CLOCK, CLOCKS[2])


def test_the_codec_and_the_middleware_read_each_others_bytes():
    """What the middleware serializes of rclpy's messages and what the codec writes (the
    nodes publish the codec's bytes) are the same messages either way round. (Not the same
    bytes: the middleware leaves its alignment padding unset.)"""
    from rclpy.serialization import deserialize_message, serialize_message

    from c130_fuel_sim import contract
    event = messages.status_array(7_500_000_000, "trial", "started", {"trial": 3, "dt": 0.5},
                                  level=messages.WARN)
    published = contract.ros_message(event)
    assert cdr.decode_diagnostic_array(serialize_message(published)) == event
    assert deserialize_message(cdr.encode_diagnostic_array(event), type(published)) == published
    # an rclpy message encodes as its record does (its level is a byte)
    assert cdr.encode_diagnostic_array(published) == cdr.encode_diagnostic_array(event)
    state = contract.levels_msg(contract.time_of(3_500_000_000), [1, 2, 3, 4, 5, 6.5], "trial 2")
    ours = cdr.encode_channels(3_500_000_000, fuel_system.TANKS, [1, 2, 3, 4, 5, 6.5], "trial 2")
    assert deserialize_message(ours, type(state)) == state
    assert cdr.JointStateDecoder()(serialize_message(state)) == \
        messages.channels(3_500_000_000, fuel_system.TANKS, [1, 2, 3, 4, 5, 6.5], "trial 2")


def test_a_stamp_a_frame_and_a_first_status_are_read_without_decoding():
    events = [bytes(STORE.serialize_cdr(m, cdr.DIAGNOSTIC_ARRAY)) for m in DIAGNOSTIC_ARRAYS]
    assert [cdr.first_status(data) for data in events] == [("", ""), ("trial", "ended")]
    assert [cdr.stamp_ns(data) for data in events] == [0, 7_500_000_000]
    assert cdr.frame_id(events[1]) == b"ab"
    states = [bytes(STORE.serialize_cdr(m, cdr.JOINT_STATE)) for m in JOINT_STATES]
    assert [cdr.frame_id(data) for data in states] == \
        [m.header.frame_id.encode() for m in JOINT_STATES]
    assert cdr.stamp_ns(bytes(STORE.serialize_cdr(CLOCKS[2], cdr.CLOCK))) == 4_000_000_007


def test_big_endian_cdr_is_refused_with_a_sentence():
    data = bytearray(STORE.serialize_cdr(DIAGNOSTIC_ARRAYS[1], cdr.DIAGNOSTIC_ARRAY))
    data[1] = 0
    with pytest.raises(cdr.CdrError, match="not a little-endian CDR"):
        cdr.decode_diagnostic_array(bytes(data))
    with pytest.raises(cdr.CdrError, match="no layout for 'std_msgs/msg/String'"):
        cdr.encode("std_msgs/msg/String", object())


@pytest.mark.parametrize("type_name", list(cdr.LAYOUTS))
def test_the_codecs_layouts_are_the_standard_definitions(type_name):
    assert cdr.layout_of(rosbag2.message_definition(type_name)) == cdr.LAYOUTS[type_name]
