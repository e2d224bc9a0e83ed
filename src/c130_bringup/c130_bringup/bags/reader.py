"""Reading our bags back, with no ROS installation: the messages of a bag's MCAP files,
as recorded (CDR bytes) or decoded. ``trials`` cuts a bag into its trials.

A bag is one ``.mcap`` file, or a split bag's ``bag_0.mcap``, ``bag_1.mcap``, ... read in
order. A finished file is read through its index: the summary's chunk indexes and each
chunk's message indexes lead straight to the records of the topics asked for, and no
other record is parsed (an evaluation wants a third of a bag's messages, and parsing
every record was most of its time). A file whose recorder was killed (no summary,
perhaps a torn last record) is read front to back, up to its last complete chunk;
``complete`` says whether every file was finished. Our messages are decoded by the
project's codec (``cdr``) where the bag's stored definition has its layout, the rest by
the definition stored in the bag (``mcap_ros2``).
"""
from __future__ import annotations

import struct
from collections.abc import Collection, Generator, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import zstandard
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, ChunkIndex, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.summary import Summary
from mcap_ros2.decoder import DecoderFactory

from c130_bringup.bags.rosbag2 import bag_files
from c130_fuel_sim import cdr


@dataclass
class BagMessage:
    topic: str
    log_time_ns: int
    message: Any
    """Of the codec's classes or of those mcap_ros2 makes at run time from the bag's
    definitions: read by its fields' names."""


@dataclass
class RawMessage:
    topic: str
    type_name: str
    log_time_ns: int
    data: bytes


class Bag:
    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self.paths = bag_files(self.directory)
        if not self.paths:
            raise FileNotFoundError(f"no .mcap file in {self.directory}")
        self.path = self.paths[0]
        self.complete = False
        self.metadata: dict[str, dict[str, str]] = {}
        self._schemas: dict[tuple[int, int], Schema] = {}  # by file and id

    def raw_messages(self, topics: Collection[str] | None = None) -> Iterator[RawMessage]:
        """Every message of ``topics`` (None: all) as recorded (CDR bytes), file after
        file, in file order."""
        finished = 0
        for index, path in enumerate(self.paths):
            finished += yield from self._file_messages(index, path, topics)
        self.complete = finished == len(self.paths)

    def _file_messages(self, index: int, path: Path,
                       topics: Collection[str] | None) -> Generator[RawMessage, None, bool]:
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

    def _indexed(self, index: int, stream: BinaryIO, summary: Summary,
                 topics: Collection[str] | None) -> Iterator[RawMessage]:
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

    def _streamed(self, index: int, path: Path,
                  topics: Collection[str] | None) -> Generator[RawMessage, None, bool]:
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

    def messages(self, topics: Collection[str] | None = None) -> Iterator[BagMessage]:
        """Every message decoded: a type whose stored definition has a layout of the codec
        (``cdr.LAYOUTS``) by the codec, any other by the definition stored in the bag."""
        factory, ours, decoders = DecoderFactory(), cdr.decoders(), {}
        for raw in self.raw_messages(topics):
            if raw.type_name not in decoders:
                schema = next(s for s in self._schemas.values() if s.name == raw.type_name)
                layout = cdr.LAYOUTS.get(raw.type_name)
                standard = layout is not None and cdr.layout_of(schema.data.decode()) == layout
                decoder = ours[raw.type_name] if standard else \
                    factory.decoder_for("cdr", schema)
                if decoder is None:  # mcap_ros2 decodes ros2msg definitions only
                    raise McapError(f"{raw.topic}: no decoder for {raw.type_name}'s definition "
                                    f"(encoded {schema.encoding!r})")
                decoders[raw.type_name] = decoder
            yield BagMessage(raw.topic, raw.log_time_ns, decoders[raw.type_name](raw.data))


_DECOMPRESS = {"": lambda data, size: data,
               "zstd": lambda data, size: zstandard.ZstdDecompressor().decompress(
                   data, max_output_size=size)}


def _chunk_records(stream: BinaryIO, chunk: ChunkIndex) -> bytes:
    """A chunk's records, decompressed (the Chunk record read at its index's offset)."""
    stream.seek(chunk.chunk_start_offset + 1 + 8 + 8 + 8 + 8 + 4)
    length, = struct.unpack("<I", stream.read(4))
    compression = stream.read(length).decode()
    size, = struct.unpack("<Q", stream.read(8))
    return _DECOMPRESS[compression](stream.read(size), chunk.uncompressed_size)


