"""Reading our bags back, with no ROS installation: every message decoded from the
definitions the bag itself stores (``mcap_ros2``), and the one way the project cuts a
bag into its trials.

A bag is one ``.mcap`` file, or a split bag's ``bag_0.mcap``, ``bag_1.mcap``, ... read in
order. A finished file is read through its index: the summary's chunk indexes and each
chunk's message indexes lead straight to the records of the topics asked for, and no
other record is parsed (an evaluation wants a third of a bag's messages, and parsing
every record was most of its time). A file whose recorder was killed (no summary,
perhaps a torn last record) is read front to back, up to its last complete chunk;
``complete`` says whether every file was finished. Our JointState and DiagnosticArray
messages are decoded by readers of their fixed layouts (where the bag's stored
definition has that layout), the rest by the definitions stored in the bag.

A trial that ran more than once (a node died while it ran, and the graph ran it again
under its number) is in the bag as often as it was started, the earlier starts cut
short: each trial is read as its latest start, with the end and the states stamped from
that start on.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
import zstandard
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from c130_bringup.bags.rosbag2 import bag_files
from c130_fuel_sim import model, protocol


@dataclass
class BagMessage:
    topic: str
    log_time_ns: int
    message: object


@dataclass
class RawMessage:
    topic: str
    type_name: str
    log_time_ns: int
    data: bytes


class Bag:
    def __init__(self, directory):
        self.directory = Path(directory)
        self.paths = bag_files(self.directory)
        if not self.paths:
            raise FileNotFoundError(f"no .mcap file in {self.directory}")
        self.path = self.paths[0]
        self.complete = False
        self.metadata: dict[str, dict[str, str]] = {}
        self._schemas: dict[tuple[int, int], Schema] = {}  # by file and id

    def raw_messages(self, topics=None) -> Iterator[RawMessage]:
        """Every message of ``topics`` (None: all) as recorded (CDR bytes), file after
        file, in file order."""
        finished = 0
        for index, path in enumerate(self.paths):
            finished += yield from self._file_messages(index, path, topics)
        self.complete = finished == len(self.paths)

    def _file_messages(self, index: int, path: Path, topics):
        """The messages of one file, through its index if it has one; returns whether it
        was finished."""
        with open(path, "rb") as stream:
            try:
                summary = SeekingReader(stream).get_summary()
            except (McapError, EOFError, ValueError, struct.error, OSError):
                summary = None  # unfinished (OSError: shorter than a footer, just begun)
            if summary is not None and summary.chunk_indexes and all(
                    c.compression in _DECOMPRESS for c in summary.chunk_indexes):
                yield from self._indexed(index, stream, summary, topics)
                return True
        return (yield from self._streamed(index, path, topics))

    def _indexed(self, index: int, stream, summary, topics) -> Iterator[RawMessage]:
        """Through the index: only the chunks that hold a wanted channel, and in them only
        the wanted records, found by their message indexes (in file order)."""
        self._schemas.update({(index, i): s for i, s in summary.schemas.items()})
        for name, record in ((m.name, m) for m in SeekingReader(stream).iter_metadata()):
            self.metadata.setdefault(name, dict(record.metadata))
        wanted = {cid: (c.topic, summary.schemas[c.schema_id].name)
                  for cid, c in summary.channels.items()
                  if topics is None or c.topic in topics}
        for chunk in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            here = [cid for cid in chunk.message_index_offsets if cid in wanted]
            if not here:
                continue
            offsets = []
            for cid in here:
                stream.seek(chunk.message_index_offsets[cid])
                head = stream.read(1 + 8 + 2 + 4)
                count = struct.unpack_from("<I", head, 11)[0] // 16
                pairs = np.frombuffer(stream.read(16 * count), dtype="<u8").reshape(-1, 2)
                offsets += [(int(offset), cid) for offset in pairs[:, 1]]
            records = _chunk_records(stream, chunk)
            for offset, cid in sorted(offsets):
                length, = struct.unpack_from("<Q", records, offset + 1)
                log_time, = struct.unpack_from("<Q", records, offset + 1 + 8 + 2 + 4)
                start = offset + 1 + 8 + 22
                topic, type_name = wanted[cid]
                yield RawMessage(topic, type_name, log_time, records[start:start + length - 22])

    def _streamed(self, index: int, path: Path, topics):
        """Front to back: a file with no summary (its recorder was killed); returns whether
        it was finished all the same."""
        channels: dict[int, tuple[str, int]] = {}
        with open(path, "rb") as stream:
            try:
                for record in StreamReader(stream, skip_magic=False).records:
                    if isinstance(record, Schema):
                        self._schemas[(index, record.id)] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = (record.topic, record.schema_id)
                    elif isinstance(record, Message):
                        topic, schema_id = channels[record.channel_id]
                        if topics is None or topic in topics:
                            yield RawMessage(topic, self._schemas[(index, schema_id)].name,
                                             record.log_time, record.data)
                    elif isinstance(record, Metadata):
                        self.metadata.setdefault(record.name, dict(record.metadata))
                    elif isinstance(record, Footer):
                        return True
            except (McapError, EOFError, ValueError, struct.error):
                pass  # a torn end: everything before it has been read
        return False

    def messages(self, topics=None) -> Iterator[BagMessage]:
        """Every message decoded with the definition stored in the bag (a type of
        ``LAYOUT_DECODERS`` whose stored definition has the standard layout by the reader
        of that layout)."""
        factory, decoders = DecoderFactory(), {}
        for raw in self.raw_messages(topics):
            if raw.type_name not in decoders:
                schema = next(s for s in self._schemas.values() if s.name == raw.type_name)
                layout = LAYOUTS.get(raw.type_name)
                standard = layout is not None and layout_of(schema.data.decode()) == layout
                decoders[raw.type_name] = LAYOUT_DECODERS[raw.type_name] if standard else \
                    factory.decoder_for("cdr", schema)
            yield BagMessage(raw.topic, raw.log_time_ns, decoders[raw.type_name](raw.data))


_DECOMPRESS = {"": lambda data, size: data,
               "zstd": lambda data, size: zstandard.ZstdDecompressor().decompress(
                   data, max_output_size=size)}


def _chunk_records(stream, chunk) -> bytes:
    """A chunk's records, decompressed (the Chunk record read at its index's offset)."""
    stream.seek(chunk.chunk_start_offset + 1 + 8 + 8 + 8 + 8 + 4)
    length, = struct.unpack("<I", stream.read(4))
    compression = stream.read(length).decode()
    size, = struct.unpack("<Q", stream.read(8))
    return _DECOMPRESS[compression](stream.read(size), chunk.uncompressed_size)


class _Stamp:
    __slots__ = ("sec", "nanosec")

    def __init__(self, sec: int, nanosec: int):
        self.sec, self.nanosec = sec, nanosec


class _Header:
    __slots__ = ("stamp", "frame_id")

    def __init__(self, stamp: _Stamp, frame_id: str):
        self.stamp, self.frame_id = stamp, frame_id


class JointStateRecord:
    """A decoded sensor_msgs/JointState: the fields our readers use."""

    __slots__ = ("header", "name", "position", "velocity", "effort")


class KeyValueRecord:
    __slots__ = ("key", "value")


class DiagnosticStatusRecord:
    __slots__ = ("level", "name", "message", "hardware_id", "values")


class DiagnosticArrayRecord:
    """A decoded diagnostic_msgs/DiagnosticArray (trial events, diagnoses, statuses)."""

    __slots__ = ("header", "status")


def _string(data: bytes, at: int) -> tuple[str, int]:
    """A CDR string at ``at`` (aligned to 4 from the body): (text, offset after it)."""
    at += -(at - 4) % 4
    length, = struct.unpack_from("<I", data, at)
    return data[at + 4:at + 3 + length].decode(), at + 4 + length


def _count(data: bytes, at: int) -> tuple[int, int]:
    """A sequence's length (aligned to 4): (count, offset after it)."""
    at += -(at - 4) % 4
    return struct.unpack_from("<I", data, at)[0], at + 4


def _strings(data: bytes, at: int) -> tuple[list[str], int]:
    count, at = _count(data, at)
    found = []
    for _ in range(count):
        text, at = _string(data, at)
        found.append(text)
    return found, at


def _doubles(data: bytes, at: int) -> tuple[list[float], int]:
    count, at = _count(data, at)
    if count:
        at += -(at - 4) % 8
    return list(struct.unpack_from(f"<{count}d", data, at)), at + 8 * count


def _header(data: bytes) -> tuple[_Header, int]:
    if data[1] != 1:
        raise ValueError("not little-endian CDR")
    sec, nanosec = struct.unpack_from("<iI", data, 4)
    frame_id, at = _string(data, 12)
    return _Header(_Stamp(sec, nanosec), frame_id), at


_STAMP = struct.Struct("<iI")
#: The shapes of the JointState messages read last: the messages of one stream in one
#: trial differ only in their stamp and their positions (the frame, the channel names and
#: the velocities and efforts are the same bytes), so most are read by two unpacks. A
#: shape: (length, the bytes from the frame to the positions, where these start and their
#: unpacker, the bytes after them, the frame, the names, the velocities, the efforts).
_SEEN_SHAPES: list[tuple] = []


def decode_joint_state(data: bytes) -> JointStateRecord:
    """A little-endian CDR sensor_msgs/JointState (``in_process_campaign.joint_state``'s
    layout, and the middleware's): header, names, positions, velocities, efforts."""
    msg = JointStateRecord()
    size = len(data)
    for length, prefix, at, positions, suffix, frame_id, names, velocity, effort \
            in _SEEN_SHAPES:
        if size == length and data.startswith(prefix, 12) and data.endswith(suffix) \
                and data[:2] == b"\x00\x01":
            msg.header = _Header(_Stamp(*_STAMP.unpack_from(data, 4)), frame_id)
            msg.name, msg.velocity, msg.effort = list(names), list(velocity), list(effort)
            msg.position = list(positions.unpack_from(data, at))
            return msg
    msg.header, at = _header(data)
    msg.name, at = _strings(data, at)
    msg.position, end = _doubles(data, at)
    at = end
    msg.velocity, at = _doubles(data, at)
    msg.effort, _ = _doubles(data, at)
    begins = end - 8 * len(msg.position)
    _SEEN_SHAPES.insert(0, (size, data[12:begins], begins,
                            struct.Struct(f"<{len(msg.position)}d"), data[end:],
                            msg.header.frame_id, tuple(msg.name), tuple(msg.velocity),
                            tuple(msg.effort)))
    del _SEEN_SHAPES[8:]
    return msg


def decode_diagnostic_array(data: bytes) -> DiagnosticArrayRecord:
    """A little-endian CDR diagnostic_msgs/DiagnosticArray: header, then each status's
    level (a byte), name, message, hardware id and key-values."""
    msg = DiagnosticArrayRecord()
    msg.header, at = _header(data)
    count, at = _count(data, at)
    msg.status = []
    for _ in range(count):
        status = DiagnosticStatusRecord()
        status.level = data[at]
        status.name, at = _string(data, at + 1)
        status.message, at = _string(data, at)
        status.hardware_id, at = _string(data, at)
        pairs, at = _count(data, at)
        status.values = []
        for _ in range(pairs):
            pair = KeyValueRecord()
            pair.key, at = _string(data, at)
            pair.value, at = _string(data, at)
            status.values.append(pair)
        msg.status.append(status)
    return msg


#: The types read by their layout when the bag stores their standard definition.
LAYOUT_DECODERS = {protocol.JOINT_STATE: decode_joint_state,
                   protocol.TOPIC_TYPES[protocol.TRIAL_EVENTS]: decode_diagnostic_array}
_TIME = {"builtin_interfaces/Time": ("int32 sec", "uint32 nanosec"),
         "std_msgs/Header": ("builtin_interfaces/Time stamp", "string frame_id")}
#: The layouts those readers decode: each definition's fields, section by section (the
#: type's own under ''), as the standard .msg files write them (held against them in a
#: test; a bag whose stored definition says otherwise is decoded by that definition).
LAYOUTS = {
    protocol.JOINT_STATE: {"": ("std_msgs/Header header", "string[] name",
                                "float64[] position", "float64[] velocity",
                                "float64[] effort"), **_TIME},
    protocol.TOPIC_TYPES[protocol.TRIAL_EVENTS]: {
        "": ("std_msgs/Header header", "DiagnosticStatus[] status"),
        "diagnostic_msgs/DiagnosticStatus": ("byte level", "string name", "string message",
                                             "string hardware_id", "KeyValue[] values"),
        "diagnostic_msgs/KeyValue": ("string key", "string value"), **_TIME}}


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


@dataclass
class RecordedTrial:
    """One trial as its bag holds it. The plant's state messages name their trial in
    ``header.frame_id``; a decision belongs to the step whose stamp it carries."""

    number: int
    started: dict[str, str]
    ended: dict[str, str] | None = None
    """The end event's fields (None: the bag holds no end for this trial)."""
    ended_count: int = 0
    """How many end events the bag holds for its latest start (one, unless something went
    wrong)."""
    stamps: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    true_levels: np.ndarray = field(default_factory=lambda: np.empty((0, model.N_TANKS)))
    decisions: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))
    """One row per step but the last (action, decision ms, model evaluations); NaN where
    the bag holds no decision for that step."""
    controller_errors: list[str] = field(default_factory=list)
    """Why the controller refused this trial, if it did (its /diagnostics statuses)."""
    diagnoses: list[dict[str, str]] = field(default_factory=list)
    """The /fuel/diagnosis statuses of its scenario, in the order they were recorded (one
    from an oracle; a diagnoser may revise)."""
    attempts: int = 1
    """How often the bag saw it start (more than once: it ran again after a node died)."""

    @property
    def scenario(self) -> str:
        """The trial's true scenario, canonical (a bag of an earlier version names the
        paper's fault number: its leak)."""
        return str(protocol.scenario_of(self.ended or self.started))

    @property
    def diagnosed(self) -> str:
        """The last diagnosis of its scenario, canonical ('' if the bag holds none)."""
        told = self.told()
        return str(told[-1][1]) if told else ""

    def told(self) -> list:
        """Its diagnoses as (decided step, or None for an oracle's; scenario); those that
        name no scenario (a user's diagnoser's mistake) are left out: ``malformed``."""
        found = []
        for values in self.diagnoses:
            try:
                found.append((protocol.decided_step(values),
                              protocol.scenario_of(values, "effective_step")))
            except ValueError:
                continue
        return found

    @property
    def malformed(self) -> int:
        """How many of its diagnoses named no scenario."""
        return len(self.diagnoses) - len(self.told())


TRIAL_TOPICS = (protocol.TRIAL_EVENTS, protocol.TRUE_LEVELS, protocol.DECISIONS,
                protocol.DIAGNOSTICS, protocol.DIAGNOSIS)


def recorded_trials(bag: Bag) -> list[RecordedTrial]:
    """Every trial the bag saw start, in order, with what the bag holds of its latest
    start (the trial's events and states are told apart from an earlier start's by their
    stamps, which only grow in a graph's life)."""
    starts: dict[int, list[tuple[int, dict[str, str]]]] = {}
    ends: dict[tuple[str, int], list[tuple[int, dict[str, str]]]] = {}  # by (run, trial)
    levels: dict[int, dict[int, np.ndarray]] = {}
    decisions: dict[int, np.ndarray] = {}
    errors: dict[tuple[str, int], list[str]] = {}
    diagnoses: dict[int, list[dict[str, str]]] = {}
    for item in bag.messages(TRIAL_TOPICS):
        msg = item.message
        if item.topic == protocol.TRUE_LEVELS:
            named = protocol.trial_of(msg)
            if named is not None:
                levels.setdefault(named[1], {})[protocol.stamp_ns(msg.header.stamp)] = \
                    protocol.read_channels(msg, model.TANKS)
        elif item.topic == protocol.DECISIONS:
            decisions[protocol.stamp_ns(msg.header.stamp)] = \
                protocol.read_channels(msg, protocol.DECISION_CHANNELS)
        elif item.topic == protocol.DIAGNOSIS:
            values = protocol.find_status(msg, protocol.DIAGNOSIS_STATUS)
            if values is not None and "scenario_id" in values:
                scenario_id = int(values["scenario_id"])
                if values.get("decided_step") == str(protocol.TRIAL_START_VERDICT):
                    diagnoses[scenario_id] = []  # a trial's start: a rerun's are its own
                diagnoses.setdefault(scenario_id, []).append(values)
        elif item.topic == protocol.DIAGNOSTICS:
            values = protocol.find_status(msg, protocol.CONTROLLER_STATUS)
            if values is not None and "trial" in values:
                # by run too: a restarted controller may refuse an earlier run's trial
                said = errors.setdefault((values.get("run", ""), int(values["trial"])), [])
                if values[""] not in said:  # (and say it again, from the history)
                    said.append(values[""])
        else:
            values = protocol.find_status(msg, protocol.TRIAL_STATUS)
            if values is None:
                continue
            stamp = protocol.stamp_ns(msg.header.stamp)
            if values[""] == protocol.TRIAL_STARTED:
                starts.setdefault(int(values["trial"]), []).append((stamp, values))
            elif values[""] == protocol.TRIAL_ENDED:
                # by run too: a trial the plant ends only when the next run's first trial
                # starts (one its controller refused) has its end in the next run's bag
                ends.setdefault((values.get("run", ""), int(values["trial"])), []).append(
                    (stamp, values))
    trials = []
    for number in sorted(starts):
        start_ns, started = max(starts[number], key=lambda start: start[0])
        run = started.get("run", "")
        mine = [(stamp, values) for stamp, values in ends.get((run, number), ())
                if stamp >= start_ns]
        trial = RecordedTrial(number, started, mine[0][1] if mine else None, len(mine),
                              attempts=len(starts[number]))
        end_ns = mine[0][0] if mine else float("inf")
        series = {s: v for s, v in levels.get(number, {}).items() if start_ns <= s <= end_ns}
        trial.stamps = np.array(sorted(series), dtype=np.int64)
        trial.true_levels = np.array([series[s] for s in trial.stamps]).reshape(-1, model.N_TANKS)
        trial.decisions = np.array([decisions.get(int(s), np.full(3, np.nan))
                                    for s in trial.stamps[:-1]]).reshape(-1, 3)
        trial.controller_errors = errors.get((run, number), [])
        trial.diagnoses = diagnoses.get(int(started.get("scenario_id", -1)), [])
        trials.append(trial)
    return trials


def recorded_inputs(bag: Bag) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Per trial number: what a diagnoser or an estimator is given, the measurements
    (/fuel/levels) and the valves the plant stepped with to reach each (/fuel/valves),
    in step order, (K + 1, 6) each, of the trial's latest start."""
    found: dict[int, dict[str, dict[int, list]]] = {}
    for item in bag.messages((protocol.LEVELS, protocol.VALVES)):
        named = protocol.trial_of(item.message)
        if named is None:
            continue
        slot = 0 if item.topic == protocol.LEVELS else 1
        names = model.TANKS if slot == 0 else model.VALVES
        # by frame too: a trial run again names its new start in its frames
        found.setdefault(named[1], {}).setdefault(item.message.header.frame_id, {}).setdefault(
            protocol.stamp_ns(item.message.header.stamp), [None, None])[slot] = \
            protocol.read_channels(item.message, names)
    inputs = {}
    for number, attempts in found.items():
        steps = max(attempts.values(), key=min)  # its latest start
        pairs = [steps[s] for s in sorted(steps) if all(x is not None for x in steps[s])]
        if pairs:
            inputs[number] = (np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs]))
    return inputs
