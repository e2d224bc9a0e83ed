"""Reading our bags back: every message with its topic, receive time and decoded value.

It reads the ``.mcap`` front to back, so a file whose recorder was killed (no summary,
perhaps a torn last record) reads up to its last complete chunk; ``complete`` says
whether the file was finished.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from mcap.exceptions import McapError
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Footer, Message, Metadata, Schema
from rclpy.serialization import deserialize_message


def message_class(type_name: str):
    """The Python class of 'sensor_msgs/msg/JointState'."""
    package, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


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
        files = sorted(self.directory.glob("*.mcap"))
        if not files:
            raise FileNotFoundError(f"no .mcap file in {self.directory}")
        self.path = files[0]
        self.complete = False
        self.metadata: dict[str, dict[str, str]] = {}

    def raw_messages(self, topics=None) -> Iterator[RawMessage]:
        """Every message as recorded (CDR bytes), in file order."""
        schemas: dict[int, Schema] = {}
        channels: dict[int, tuple[str, str]] = {}
        with open(self.path, "rb") as stream:
            try:
                for record in StreamReader(stream, skip_magic=False).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = (record.topic, schemas[record.schema_id].name)
                    elif isinstance(record, Message):
                        topic, type_name = channels[record.channel_id]
                        if topics is None or topic in topics:
                            yield RawMessage(topic, type_name, record.log_time, record.data)
                    elif isinstance(record, Metadata):
                        self.metadata[record.name] = dict(record.metadata)
                    elif isinstance(record, Footer):
                        self.complete = True
            except (McapError, EOFError, ValueError):
                return  # a torn end: everything before it has been read

    def messages(self, topics=None) -> Iterator[BagMessage]:
        """Every message decoded into its ROS type."""
        classes: dict[str, type] = {}
        for raw in self.raw_messages(topics):
            if raw.type_name not in classes:
                classes[raw.type_name] = message_class(raw.type_name)
            yield BagMessage(raw.topic, raw.log_time_ns,
                             deserialize_message(raw.data, classes[raw.type_name]))
