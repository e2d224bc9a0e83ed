"""Writing a rosbag2-compatible bag directory (``metadata.yaml`` + chunked, compressed
``.mcap`` files), with no ROS in it: the recorder node writes the CDR bytes DDS delivers,
the in-process transport the bytes it encodes itself, through this one writer, so
``evaluate`` cannot tell which transport made a bag.

A bag whose writer died is continued in its next file, as rosbag2 splits a bag
(``bag_0.mcap``, ``bag_1.mcap``, one ``metadata.yaml`` listing them): each earlier file
left unfinished is first rewritten finished from what it holds up to its last complete
record (what ``ros2 bag reindex`` and ``mcap recover`` do), so every reader, ``rosbags``
too, reads the whole bag.
"""
from __future__ import annotations

import os
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer

from c130_bringup.bags import rosbag2
from c130_bringup.bags.reader import Bag
from c130_fuel_sim.parameters import Param

COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
               "none": CompressionType.NONE}

#: The recorder node's parameters (ROS-free, as every table: docs/nodes.md is generated
#: from them).
RECORDER = (
    Param("bag", "", "the bag directory to create (it must not hold a bag already); set "
          "while recording, the directory of the next bag"),
    Param("compression", "zstd", "chunk compression", choices=tuple(COMPRESSION)),
    Param("chunk_size", 256 * 1024, "bytes of messages per chunk before it is written",
          bounds=(1024, 64 * 1024 * 1024)),
    Param("custom_data", [""], "key=value strings kept in metadata.yaml's custom_data and "
          "the file's 'c130_condition' metadata record (what the run was); set with the "
          "next bag"),
    Param("continue_bag", False, "read at start-up: 'bag' holds the bag of a recorder that "
          "died; its files are made whole and this one writes the next (bag_N.mcap)"),
    Param("after_ns", -1, "read at start-up: leave out the messages of the plant's steps "
          "stamped up to this (ns): what a continued bag holds already (-1: none)",
          bounds=(-1, 2**62)),
)
#: The metadata record that says which condition a bag holds (``evaluate`` reads it).
CONDITION_RECORD = "c130_condition"


class WriteThrough:
    """The file as mcap's Writer sees it: each write goes straight to the OS, so what the
    writer has written is in the file even if we are killed. (Handed a raw file, Writer
    wraps it in a BufferedWriter that it never flushes; this is not a RawIOBase.)"""

    def __init__(self, path: Path):
        self._file = open(path, "wb", buffering=0)

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view, written = memoryview(data), 0
        while written < len(view):
            written += self._file.write(view[written:])
        return written

    def tell(self) -> int:
        return self._file.tell()

    def flush(self) -> None:
        """Nothing is held back."""

    def close(self) -> None:
        self._file.close()


class BagExists(FileExistsError):
    """The directory already holds a bag; a recording never overwrites one."""


@dataclass
class FileSummary:
    """What one finished file of a bag holds, for ``metadata.yaml``."""

    path: str
    start_ns: int
    end_ns: int
    counts: dict[str, int] = field(default_factory=dict)
    """Messages by topic."""
    topics: dict[str, dict] = field(default_factory=dict)
    """Each topic's type and offered QoS, as ``BagWriter.topics`` holds them."""

    def record(self) -> dict:
        return {"path": self.path, "start_ns": self.start_ns, "end_ns": self.end_ns,
                "message_count": sum(self.counts.values())}


def finished_file(path: Path, compression: str = "zstd") -> FileSummary:
    """The file at ``path``, made a finished MCAP file if its writer died first (rewritten
    from its records up to the torn end: schemas, channels, messages with their times and
    sequence numbers, metadata records), and what it holds."""
    summary = FileSummary(path.name, 0, 0)
    records, complete = [], False
    with open(path, "rb") as stream:
        try:
            for record in StreamReader(stream, skip_magic=False).records:
                records.append(record)
                complete = complete or isinstance(record, Footer)
        except (McapError, EOFError, ValueError, struct.error):
            pass  # a torn end: what came before it stays
    if not complete:
        partial = path.with_suffix(".mcap.partial")
        with open(partial, "wb") as out:
            writer = Writer(out, compression=COMPRESSION[compression])
            header = next((r for r in records if isinstance(r, Header)), None)
            writer.start(profile=Profile.ROS2, library=header.library if header else "")
            schema_ids: dict[int, int] = {}  # the new file's ids, by the torn file's
            channel_ids: dict[int, int] = {}
            for record in records:
                if isinstance(record, Schema) and record.id not in schema_ids:
                    schema_ids[record.id] = writer.register_schema(record.name, record.encoding,
                                                                   record.data)
                elif isinstance(record, Channel) and record.id not in channel_ids:
                    channel_ids[record.id] = writer.register_channel(
                        record.topic, record.message_encoding, schema_ids[record.schema_id],
                        dict(record.metadata))
                elif isinstance(record, Message):
                    writer.add_message(channel_ids[record.channel_id], record.log_time,
                                       record.data, record.publish_time, record.sequence)
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
            writer.finish()
        os.replace(partial, path)
    schemas = {r.id: r.name for r in records if isinstance(r, Schema)}
    channels = {r.id: r for r in records if isinstance(r, Channel)}
    times = [r.log_time for r in records if isinstance(r, Message)]
    summary.start_ns, summary.end_ns = (min(times), max(times)) if times else (0, 0)
    for record in records:
        if isinstance(record, Message):
            topic = channels[record.channel_id].topic
            summary.counts[topic] = summary.counts.get(topic, 0) + 1
    for channel in channels.values():
        summary.topics.setdefault(channel.topic, {
            "name": channel.topic, "type": schemas.get(channel.schema_id, ""),
            "offered_qos_profiles": yaml.safe_load(
                channel.metadata.get("offered_qos_profiles", "")) or [],
            "type_description_hash": ""})
    return summary


class BagWriter:
    """One bag: ``add_channel`` for a topic before its first ``write``; ``flush`` ends the
    chunk in progress and rewrites ``metadata.yaml`` (a kill after it loses nothing
    written before); ``finish`` writes the summary and the rosbag2 metadata record."""

    def __init__(self, directory: str | Path, custom_data: dict[str, str] | None = None,
                 compression: str = "zstd", chunk_size: int = 256 * 1024,
                 library: str = "c130_bringup", continue_bag: bool = False):
        """``continue_bag``: the directory holds a bag (its writer died): its files are
        made whole and this writer writes the next one."""
        self.directory = Path(directory)
        self.earlier: list[FileSummary] = []
        if continue_bag:
            self.earlier = self._continued(compression)
        elif self.holds_bag(self.directory):
            raise BagExists(f"{self.directory} holds a bag already")
        self.directory.mkdir(parents=True, exist_ok=True)
        self.custom_data = dict(custom_data or {})
        self.file_name = f"{self.directory.name}_{len(self.earlier)}.mcap"
        self.stream = WriteThrough(self.directory / self.file_name)
        # Writer asks for a file object but calls only write, tell and flush
        self.writer = Writer(self.stream, chunk_size=chunk_size,  # type: ignore[arg-type]
                             compression=COMPRESSION[compression])
        self.writer.start(profile=Profile.ROS2, library=library)
        if self.custom_data:
            self.writer.add_metadata(CONDITION_RECORD, self.custom_data)
        self.topics: dict[str, dict] = {}
        self.schemas: dict[str, int] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.written = 0
        self.finished = False
        self._write_metadata()

    def _continued(self, compression: str) -> list[FileSummary]:
        """The bag's files so far, each finished, with the type hashes its metadata.yaml
        recorded."""
        if not self.holds_bag(self.directory):
            raise FileNotFoundError(f"{self.directory} holds no bag to continue")
        hashes = {}
        metadata = self.directory / "metadata.yaml"
        if metadata.exists():
            info = yaml.safe_load(metadata.read_text())["rosbag2_bagfile_information"]
            hashes = {t["topic_metadata"]["name"]: t["topic_metadata"]["type_description_hash"]
                      for t in info["topics_with_message_count"]}
        files = [finished_file(path, compression)
                 for path in rosbag2.bag_files(self.directory)]
        for summary in files:
            for name, topic in summary.topics.items():
                topic["type_description_hash"] = hashes.get(name, "")
        return files

    @staticmethod
    def holds_bag(directory: str | Path) -> bool:
        directory = Path(directory)
        return (directory / "metadata.yaml").exists() or any(directory.glob("*.mcap"))

    def has_channel(self, topic: str) -> bool:
        return topic in self.topics

    def add_channel(self, topic: str, type_name: str, offered_qos: list[dict],
                    type_hash: str = "") -> None:
        """The topic's schema (once per type) and channel, with the QoS its writers offer
        (``rosbag2.qos_dicts``) and the type hash, as rosbag2 records them; a topic the
        bag's earlier files have keeps theirs (readers take a topic's files together only
        when they agree on it, as rosbag2's splits do)."""
        earlier = next((summary.topics[topic] for summary in self.earlier
                        if topic in summary.topics), None)
        if earlier is not None:
            offered_qos = earlier["offered_qos_profiles"]
            type_hash = earlier["type_description_hash"] or type_hash
        if type_name not in self.schemas:
            self.schemas[type_name] = self.writer.register_schema(
                name=type_name, encoding=SchemaEncoding.ROS2,
                data=rosbag2.message_definition(type_name).encode())
        channel_id = self.writer.register_channel(
            topic=topic, message_encoding=MessageEncoding.CDR, schema_id=self.schemas[type_name],
            metadata={"offered_qos_profiles": rosbag2.dump_qos(offered_qos)})
        self.topics[topic] = {"name": topic, "type": type_name, "channel_id": channel_id,
                              "offered_qos_profiles": offered_qos,
                              "type_description_hash": type_hash, "message_count": 0}

    def write(self, topic: str, data: bytes, log_time_ns: int | None = None) -> None:
        if self.finished:
            return
        record = self.topics[topic]
        now = time.time_ns() if log_time_ns is None else log_time_ns
        self.writer.add_message(record["channel_id"], log_time=now, data=data,
                                publish_time=now, sequence=record["message_count"])
        record["message_count"] += 1
        self.written += 1
        self.start_ns = now if self.start_ns is None else self.start_ns
        self.end_ns = now

    def flush(self) -> None:
        self.writer.flush()
        self._write_metadata()

    def _metadata(self) -> dict:
        """Every file of the bag (the earlier ones, then this one) and every topic, its
        messages counted over them all."""
        topics: dict[str, dict] = {}
        for summary in self.earlier:
            for name, topic in summary.topics.items():
                merged = topics.setdefault(name, {**topic, "message_count": 0})
                merged["message_count"] += summary.counts.get(name, 0)
        for name, topic in self.topics.items():
            merged = topics.setdefault(name, {**topic, "message_count": 0})
            merged.update({k: v for k, v in topic.items()
                           if k not in ("channel_id", "message_count")})
            merged["message_count"] += topic["message_count"]
        now = time.time_ns()
        files = [summary.record() for summary in self.earlier] + [{
            "path": self.file_name, "start_ns": self.start_ns or now,
            "end_ns": self.end_ns or now,
            "message_count": sum(t["message_count"] for t in self.topics.values())}]
        return rosbag2.bag_metadata(
            files, [{k: v for k, v in t.items() if k != "channel_id"} for t in topics.values()],
            self.custom_data)

    def _write_metadata(self) -> None:
        """Atomically, so a reader (or a kill) never meets half a file."""
        target = self.directory / "metadata.yaml"
        partial = target.with_suffix(".yaml.partial")
        partial.write_text(rosbag2.dump_metadata(self._metadata()))
        partial.replace(target)

    def finish(self) -> None:
        if self.finished:
            return
        self.finished = True
        metadata = self._metadata()
        self.writer.add_metadata("rosbag2", {"serialized_metadata": rosbag2.dump_metadata(
            metadata["rosbag2_bagfile_information"])})
        self.writer.finish()
        self.stream.close()
        self._write_metadata()


def copy_bag(source: Path, target: Path, custom_data: dict[str, str],
             compression: str = "zstd") -> None:
    """The bag at ``source`` written again at ``target``, message for message (the recorded
    bytes and log times, each topic with its type, offered QoS and type hash), under
    ``custom_data``: a condition that grew keeps its trials under its new identity."""
    info = yaml.safe_load((source / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    topics = {t["topic_metadata"]["name"]: t["topic_metadata"]
              for t in info["topics_with_message_count"]}
    writer = BagWriter(target, custom_data, compression)
    for raw in Bag(source).raw_messages():
        if not writer.has_channel(raw.topic):
            meta = topics.get(raw.topic, {})
            writer.add_channel(raw.topic, raw.type_name, meta.get("offered_qos_profiles", []),
                               meta.get("type_description_hash", ""))
        writer.write(raw.topic, raw.data, raw.log_time_ns)
    writer.finish()
