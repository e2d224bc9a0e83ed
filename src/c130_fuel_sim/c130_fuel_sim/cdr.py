"""The one CDR codec of the project, with no ROS in it: the layouts of the contract's
message types (``sensor_msgs/JointState``, ``diagnostic_msgs/DiagnosticArray``,
``rosgraph_msgs/Clock``, and the ``builtin_interfaces/Time`` stamps and
``std_msgs/Header`` frames in them), little-endian, as the middleware writes them.

The nodes publish their per-step streams as its bytes (rclpy takes a serialized message
as it is: building an rclpy message and converting it cost about a third of a publish,
and the plant publishes seven a step), the in-process transport encodes with it what the
graph's nodes would publish, the bag
reader decodes with it what the bags hold (where a bag's stored definition has the
standard layout: ``LAYOUTS``), and the recorder and the live server read a message's
stamp, frame or first status from its bytes without decoding the rest. It is held
against ``mcap_ros2``'s decoder and ``rosbags``' serializer on every layout
(``src/c130_bringup/test/test_cdr.py``).

Encoders take any object with the message's fields: a ``c130_fuel_sim.messages`` record
or an rclpy message; decoders return ``messages`` records.

Alignment counts from the end of the 4-byte encapsulation header; a string is its length
(with its NUL) and its bytes with the NUL; a sequence its length and its elements.
"""
from __future__ import annotations

import functools
import struct
from collections.abc import Callable, Collection, Sequence
from typing import Any

from c130_fuel_sim import messages, protocol

#: The encapsulation header of little-endian plain CDR (what rmw_fastrtps writes).
LITTLE_ENDIAN = b"\x00\x01\x00\x00"
JOINT_STATE = protocol.JOINT_STATE
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
CLOCK = "rosgraph_msgs/msg/Clock"

_STAMP = struct.Struct("<iI")
_COUNT = struct.Struct("<I")


class CdrError(ValueError):
    """Bytes that are not a message of the layout asked for."""


# --- writing ------------------------------------------------------------------------------
def _pad(out: bytearray, alignment: int) -> None:
    out += bytes(-(len(out) - 4) % alignment)


def _string(out: bytearray, text: str) -> None:
    _pad(out, 4)
    data = text.encode()
    out += _COUNT.pack(len(data) + 1) + data + b"\0"


def _strings(out: bytearray, texts: Sequence[str]) -> None:
    _pad(out, 4)
    out += _COUNT.pack(len(texts))
    for text in texts:
        _string(out, text)


def _doubles(out: bytearray, values: Collection[float]) -> None:
    _pad(out, 4)
    out += _COUNT.pack(len(values))
    if len(values):
        _pad(out, 8)
        out += struct.pack(f"<{len(values)}d", *values)


def _header(out: bytearray, stamp_ns: int, frame_id: str) -> None:
    out += _STAMP.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
    _string(out, frame_id)


def _ns(stamp: messages.Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


@functools.lru_cache(maxsize=1024)
def _frame(frame_id: str) -> bytes:
    """A header's frame string, as it follows the stamp (4-aligned there)."""
    out = bytearray(LITTLE_ENDIAN)
    _string(out, frame_id)
    return bytes(out[4:])


@functools.lru_cache(maxsize=1024)
def _channel_layout(names: tuple[str, ...], count: int, at: int) -> tuple[bytes, struct.Struct]:
    """What a JointState of ``count`` channels ``names`` holds between its header (ending
    at ``at`` mod 8 after the encapsulation) and its positions: the names, the positions'
    count and its padding; and the positions' packer. The same few channel sets go out
    every step: their layout is written once."""
    out = bytearray(LITTLE_ENDIAN + bytes(at))
    _strings(out, names)
    _pad(out, 4)
    out += _COUNT.pack(count)
    if count:
        _pad(out, 8)
    return bytes(out[4 + at:]), struct.Struct(f"<{count}d")


#: A JointState's velocity and effort, both empty, after its positions (8-aligned there).
_NO_VELOCITY_EFFORT = bytes(8)


def encode_channels(stamp_ns: int, names: Sequence[str], values: Collection[float],
                    frame_id: str = "") -> bytes:
    """A JointState of the contract (``messages.channels``) straight from its parts: the
    plant sends seven a step, the in-process transport writes as many (its layout up to
    the positions comes from ``_channel_layout``: the bytes are ``encode_joint_state``'s)."""
    head = LITTLE_ENDIAN + _STAMP.pack(stamp_ns // 1_000_000_000,
                                       stamp_ns % 1_000_000_000) + _frame(frame_id)
    layout, positions = _channel_layout(
        names if isinstance(names, tuple) else tuple(names), len(values), (len(head) - 4) % 8)
    return b"".join((head, layout, positions.pack(*values), _NO_VELOCITY_EFFORT))


def encode_joint_state(msg: messages.JointState) -> bytes:
    out = bytearray(LITTLE_ENDIAN)
    _header(out, _ns(msg.header.stamp), msg.header.frame_id)
    _strings(out, msg.name)
    for values in (msg.position, msg.velocity, msg.effort):
        _doubles(out, values)
    return bytes(out)


def _level(level: int | bytes) -> int:
    """A status level as a number: rclpy's messages hold it as one byte."""
    return level[0] if isinstance(level, (bytes, bytearray)) else int(level)


def encode_diagnostic_array(msg: messages.DiagnosticArray) -> bytes:
    out = bytearray(LITTLE_ENDIAN)
    _header(out, _ns(msg.header.stamp), msg.header.frame_id)
    _pad(out, 4)
    out += _COUNT.pack(len(msg.status))
    for status in msg.status:
        out.append(_level(status.level))
        for text in (status.name, status.message, status.hardware_id):
            _string(out, text)
        _pad(out, 4)
        out += _COUNT.pack(len(status.values))
        for pair in status.values:
            _string(out, pair.key)
            _string(out, pair.value)
    return bytes(out)


def encode_clock(msg: messages.Clock) -> bytes:
    return LITTLE_ENDIAN + _STAMP.pack(msg.clock.sec, msg.clock.nanosec)


def encode_clock_at(stamp_ns: int) -> bytes:
    """The Clock of sim time ``stamp_ns`` straight from it (the plant sends one a step)."""
    return LITTLE_ENDIAN + _STAMP.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)


#: rclpy's messages or ours (``c130_fuel_sim.messages``, the same fields), by type name.
ENCODERS: dict[str, Callable[[Any], bytes]] = {
    JOINT_STATE: encode_joint_state, DIAGNOSTIC_ARRAY: encode_diagnostic_array,
    CLOCK: encode_clock}


def encode(type_name: str, msg: Any) -> bytes:
    """``msg`` of the type ``type_name`` (``sensor_msgs/msg/JointState``) as CDR bytes."""
    try:
        return ENCODERS[type_name](msg)
    except KeyError:
        raise CdrError(f"no layout for {type_name!r} (the codec has "
                       f"{', '.join(ENCODERS)})") from None


# --- reading ------------------------------------------------------------------------------
def _check(data: bytes) -> None:
    if len(data) < 12 or data[1] != 1:
        raise CdrError("not a little-endian CDR message with a stamp")


def _read_string(data: bytes, at: int) -> tuple[str, int]:
    """A string at ``at`` (aligned to 4): (text, offset after it)."""
    at += -(at - 4) % 4
    length, = _COUNT.unpack_from(data, at)
    return data[at + 4:at + 3 + length].decode(), at + 4 + length


def _read_count(data: bytes, at: int) -> tuple[int, int]:
    at += -(at - 4) % 4
    return _COUNT.unpack_from(data, at)[0], at + 4


def _read_strings(data: bytes, at: int) -> tuple[list[str], int]:
    count, at = _read_count(data, at)
    found = []
    for _ in range(count):
        text, at = _read_string(data, at)
        found.append(text)
    return found, at


def _read_doubles(data: bytes, at: int) -> tuple[list[float], int]:
    count, at = _read_count(data, at)
    if count:
        at += -(at - 4) % 8
    return list(struct.unpack_from(f"<{count}d", data, at)), at + 8 * count


def _read_header(data: bytes) -> tuple[messages.Header, int]:
    _check(data)
    sec, nanosec = _STAMP.unpack_from(data, 4)
    frame_id, at = _read_string(data, 12)
    return messages.Header(messages.Time(sec, nanosec), frame_id), at


def stamp_ns(data: bytes) -> int:
    """The stamp of a message of the contract without decoding it: a JointState, a
    DiagnosticArray (their Header) and a Clock all begin with a Time."""
    _check(data)
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


def frame_id(data: bytes) -> bytes:
    """The header's ``frame_id`` of a JointState or a DiagnosticArray, raw (the plant's
    trial frame), without decoding the rest."""
    _check(data)
    length, = _COUNT.unpack_from(data, 12)
    return data[16:16 + max(0, length - 1)]


def first_status(data: bytes) -> tuple[str, str]:
    """(name, message) of the first status of a DiagnosticArray (a trial event:
    ``trial``, ``started``; ('', '') with none), without decoding the rest."""
    _, at = _read_header(data)
    count, at = _read_count(data, at)
    if count == 0:
        return "", ""
    name, at = _read_string(data, at + 1)  # after the level byte
    message, _ = _read_string(data, at)
    return name, message


def decode_diagnostic_array(data: bytes) -> messages.DiagnosticArray:
    header, at = _read_header(data)
    count, at = _read_count(data, at)
    statuses = []
    for _ in range(count):
        level = data[at]
        name, at = _read_string(data, at + 1)
        message, at = _read_string(data, at)
        hardware_id, at = _read_string(data, at)
        pairs, at = _read_count(data, at)
        values = []
        for _ in range(pairs):
            key, at = _read_string(data, at)
            value, at = _read_string(data, at)
            values.append(messages.KeyValue(key, value))
        statuses.append(messages.DiagnosticStatus(level, name, message, hardware_id, values))
    return messages.DiagnosticArray(header, statuses)


def decode_clock(data: bytes) -> messages.Clock:
    _check(data)
    return messages.Clock(messages.Time(*_STAMP.unpack_from(data, 4)))


class JointStateDecoder:
    """Decodes JointStates, remembering the shapes it has read: the messages of one stream
    in one trial differ only in their stamp and their positions (the frame, the channel
    names and the velocities and efforts are the same bytes), so most are read by two
    unpacks. One decoder per reader of a bag: what it remembers is its own."""

    #: Shapes kept, newest first (a bag's few streams, each in its trial).
    KEPT = 8

    def __init__(self) -> None:
        # (length, the bytes from the frame to the positions, where these start and their
        # unpacker, the bytes after them, the frame, the names, the velocities, the efforts)
        self.shapes: list[tuple] = []

    def __call__(self, data: bytes) -> messages.JointState:
        size = len(data)
        for length, prefix, at, positions, suffix, frame, names, velocity, effort \
                in self.shapes:
            if size == length and data.startswith(prefix, 12) and data.endswith(suffix) \
                    and data[:2] == b"\x00\x01":
                return messages.JointState(
                    messages.Header(messages.Time(*_STAMP.unpack_from(data, 4)), frame),
                    list(names), list(positions.unpack_from(data, at)), list(velocity),
                    list(effort))
        header, at = _read_header(data)
        names, at = _read_strings(data, at)
        position, end = _read_doubles(data, at)
        velocity, at = _read_doubles(data, end)
        effort, _ = _read_doubles(data, at)
        begins = end - 8 * len(position)
        self.shapes.insert(0, (size, data[12:begins], begins,
                               struct.Struct(f"<{len(position)}d"), data[end:],
                               header.frame_id, tuple(names), tuple(velocity), tuple(effort)))
        del self.shapes[self.KEPT:]
        return messages.JointState(header, names, position, velocity, effort)


def decoders() -> dict[str, Callable[[bytes], object]]:
    """A decoder per layout (a JointState decoder of its own: it remembers shapes)."""
    return {JOINT_STATE: JointStateDecoder(), DIAGNOSTIC_ARRAY: decode_diagnostic_array,
            CLOCK: decode_clock}


_TIME = {"builtin_interfaces/Time": ("int32 sec", "uint32 nanosec"),
         "std_msgs/Header": ("builtin_interfaces/Time stamp", "string frame_id")}
#: The layouts the codec reads and writes: each definition's fields, section by section
#: (the type's own under ''), as the standard .msg files write them (held against them in
#: a test; a bag whose stored definition says otherwise is decoded by that definition).
LAYOUTS = {
    JOINT_STATE: {"": ("std_msgs/Header header", "string[] name", "float64[] position",
                       "float64[] velocity", "float64[] effort"), **_TIME},
    DIAGNOSTIC_ARRAY: {
        "": ("std_msgs/Header header", "DiagnosticStatus[] status"),
        "diagnostic_msgs/DiagnosticStatus": ("byte level", "string name", "string message",
                                             "string hardware_id", "KeyValue[] values"),
        "diagnostic_msgs/KeyValue": ("string key", "string value"), **_TIME},
    CLOCK: {"": ("builtin_interfaces/Time clock",),
            "builtin_interfaces/Time": _TIME["builtin_interfaces/Time"]},
}


def layout_of(definition: str) -> dict[str, tuple[str, ...]]:
    """A stored definition's fields (type and name), section by section: what decides the
    bytes, without the comments, constants and default values that do not."""
    sections: dict[str, tuple[str, ...]] = {}
    for section in definition.split("=" * 80 + "\n"):
        name, fields = "", []
        for line in section.splitlines():
            words = line.split("#", 1)[0].split()
            if not words:
                continue
            if words[0] == "MSG:":
                name = words[1] if len(words) > 1 else ""
            elif len(words) >= 2 and "=" not in words[1]:  # a field, not a constant
                fields.append(f"{words[0]} {words[1]}")
        sections[name] = tuple(fields)
    return sections
