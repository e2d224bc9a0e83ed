"""Writing a rosbag2-compatible bag directory (``metadata.yaml`` + one chunked, compressed
``.mcap``), with no ROS in it: the recorder node writes the CDR bytes DDS delivers, the
in-process transport the bytes it encodes itself, through this one writer, so
``evaluate`` cannot tell which transport made a bag.
"""
from __future__ import annotations

import time
from pathlib import Path

from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer

from c130_fuel_sim.parameters import Param

from . import bag_format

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
)
#: The metadata record that says which condition a bag holds (``evaluate`` reads it).
CONDITION_RECORD = "c130_condition"


class WriteThrough:
    """The file as mcap's Writer sees it: each write goes straight to the OS, so what the
    writer has written is in the file even if we are killed. (Handed a raw file, Writer
    wraps it in a BufferedWriter that it never flushes; this is not a RawIOBase.)"""

    def __init__(self, path: Path):
        self._file = open(path, "wb", buffering=0)

    def write(self, data) -> int:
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


class BagWriter:
    """One bag: ``add_channel`` for a topic before its first ``write``; ``flush`` ends the
    chunk in progress and rewrites ``metadata.yaml`` (a kill after it loses nothing
    written before); ``finish`` writes the summary and the rosbag2 metadata record."""

    def __init__(self, directory, custom_data: dict[str, str] | None = None,
                 compression: str = "zstd", chunk_size: int = 256 * 1024,
                 library: str = "c130_bringup"):
        self.directory = Path(directory)
        if self.holds_bag(self.directory):
            raise BagExists(f"{self.directory} holds a bag already")
        self.directory.mkdir(parents=True, exist_ok=True)
        self.custom_data = dict(custom_data or {})
        self.file_name = f"{self.directory.name}_0.mcap"
        self.stream = WriteThrough(self.directory / self.file_name)
        self.writer = Writer(self.stream, chunk_size=chunk_size,
                             compression=COMPRESSION[compression])
        self.writer.start(profile=Profile.ROS2, library=library)
        if self.custom_data:
            self.writer.add_metadata(CONDITION_RECORD, self.custom_data)
        self.topics: dict[str, dict] = {}
        self.schemas: dict[str, int] = {}
        self.start_ns = self.end_ns = None
        self.written = 0
        self.finished = False
        self._write_metadata()

    @staticmethod
    def holds_bag(directory) -> bool:
        directory = Path(directory)
        return (directory / "metadata.yaml").exists() or any(directory.glob("*.mcap"))

    def has_channel(self, topic: str) -> bool:
        return topic in self.topics

    def add_channel(self, topic: str, type_name: str, offered_qos: list[dict],
                    type_hash: str = "") -> None:
        """The topic's schema (once per type) and channel, with the QoS its writers offer
        (``bag_format.qos_dicts``) and the type hash, as rosbag2 records them."""
        if type_name not in self.schemas:
            self.schemas[type_name] = self.writer.register_schema(
                name=type_name, encoding=SchemaEncoding.ROS2,
                data=bag_format.message_definition(type_name).encode())
        channel_id = self.writer.register_channel(
            topic=topic, message_encoding=MessageEncoding.CDR, schema_id=self.schemas[type_name],
            metadata={"offered_qos_profiles": bag_format.dump_qos(offered_qos)})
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
        topics = [{k: v for k, v in t.items() if k != "channel_id"} for t in self.topics.values()]
        now = time.time_ns()
        return bag_format.bag_metadata(self.file_name, topics, self.start_ns or now,
                                       self.end_ns or now, self.custom_data)

    def _write_metadata(self) -> None:
        """Atomically, so a reader (or a kill) never meets half a file."""
        target = self.directory / "metadata.yaml"
        partial = target.with_suffix(".yaml.partial")
        partial.write_text(bag_format.dump_metadata(self._metadata()))
        partial.replace(target)

    def finish(self) -> None:
        if self.finished:
            return
        self.finished = True
        metadata = self._metadata()
        self.writer.add_metadata("rosbag2", {"serialized_metadata": bag_format.dump_metadata(
            metadata["rosbag2_bagfile_information"])})
        self.writer.finish()
        self.stream.close()
        self._write_metadata()
