"""Clients of the live view's Foxglove WebSocket (subprotocol ``foxglove.sdk.v1``), for
scripts, the tests and the bench: ``LiveClient`` subscribes to topics and decodes each
message with the schema the server advertised (as any Foxglove client does);
``StalledClient`` subscribes and then never reads a byte, the worst client a server can
have.
"""
from __future__ import annotations

import base64
import json
import os
import socket
import struct
import time
from contextlib import ExitStack
from dataclasses import dataclass

from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA, TIME = 1, 2


@dataclass
class Received:
    topic: str
    log_time_ns: int
    message: object
    """Decoded: a ROS message object for a ``cdr`` channel, a dict for ``json``."""


class LiveClient:
    """``LiveClient(url)``; ``subscribe(topics)``; ``receive(timeout)`` one message (or
    None). ``channels`` holds the advertised channels by topic; ``time_ns`` the newest
    server time."""

    def __init__(self, url: str, timeout: float = 10.0):
        self._stack = ExitStack()  # websockets wants its connection used as a context
        self.socket = self._stack.enter_context(connect(
            url, subprotocols=[SUBPROTOCOL], open_timeout=timeout, max_size=None))
        self.server_info: dict = {}
        self.channels: dict[str, dict] = {}
        self.time_ns: int | None = None
        self._subscribed: dict[int, dict] = {}
        self._decoders: dict[int, object] = {}
        self._factory = DecoderFactory()
        deadline = time.monotonic() + timeout
        while not (self.server_info and self.channels):
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"{url}: no serverInfo and advertise within {timeout} s")
            self._handle(self.socket.recv(timeout=left))

    def subscribe(self, topics) -> None:
        missing = sorted(set(topics) - set(self.channels))
        if missing:
            raise KeyError(f"not advertised: {', '.join(missing)}")
        subscriptions = []
        for topic in topics:
            channel = self.channels[topic]
            subscription = len(self._subscribed) + 1
            self._subscribed[subscription] = channel
            subscriptions.append({"id": subscription, "channelId": channel["id"]})
        self.socket.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def receive(self, timeout: float) -> Received | None:
        """The next message of a subscribed channel, decoded; None if none came in time."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            try:
                found = self._handle(self.socket.recv(timeout=left))
            except TimeoutError:
                return None
            if found is not None:
                return found
        return None

    def _handle(self, frame) -> Received | None:
        if isinstance(frame, str):
            message = json.loads(frame)
            if message["op"] == "serverInfo":
                self.server_info = message
            elif message["op"] == "advertise":
                for channel in message["channels"]:
                    self.channels[channel["topic"]] = channel
            return None
        if frame[0] == TIME:
            (self.time_ns,) = struct.unpack_from("<Q", frame, 1)
            return None
        if frame[0] != MESSAGE_DATA:
            return None
        subscription, log_time = struct.unpack_from("<IQ", frame, 1)
        channel = self._subscribed[subscription]
        return Received(channel["topic"], log_time, self._decode(subscription, channel,
                                                                 frame[13:]))

    def _decode(self, subscription: int, channel: dict, payload: bytes):
        if channel["encoding"] == "json":
            return json.loads(payload)
        if subscription not in self._decoders:
            self._decoders[subscription] = self._factory.decoder_for(channel["encoding"], Schema(
                id=subscription, name=channel["schemaName"], encoding=channel["schemaEncoding"],
                data=channel["schema"].encode()))
        return self._decoders[subscription](payload)

    def close(self) -> None:
        self._stack.close()

    def __enter__(self) -> LiveClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class StalledClient:
    """Connects, subscribes to ``topics`` (every advertised one if None) and never reads
    again: its receive buffer is made small, so the server's writes stall at once. A raw
    socket, since a WebSocket library would keep reading in the background."""

    def __init__(self, host: str, port: int, topics=None, timeout: float = 10.0):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        self.sock.settimeout(timeout)
        self.sock.connect((host, port))
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                           f"Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {SUBPROTOCOL}"
                           "\r\n\r\n").encode())
        self._buffer = b""
        while b"\r\n\r\n" not in self._buffer:
            self._buffer += self._read()
        head, self._buffer = self._buffer.split(b"\r\n\r\n", 1)
        if b" 101 " not in head.split(b"\r\n")[0]:
            raise ConnectionError(f"handshake refused: {head.splitlines()[0]!r}")
        channels = None
        while channels is None:  # serverInfo, then advertise
            text = self._text_frame()
            if text is not None and json.loads(text).get("op") == "advertise":
                channels = json.loads(text)["channels"]
        wanted = [c for c in channels if topics is None or c["topic"] in topics]
        self.subscribed = [c["topic"] for c in wanted]
        self._send_text(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": i + 1, "channelId": c["id"]} for i, c in enumerate(wanted)]}))

    def _read(self) -> bytes:
        data = self.sock.recv(65536)
        if not data:
            raise ConnectionError("the server closed the connection")
        return data

    def _text_frame(self) -> str | None:
        """The next frame (server frames are not masked); its text if it is one."""
        while len(self._buffer) < 2:
            self._buffer += self._read()
        opcode, length = self._buffer[0] & 0x0F, self._buffer[1] & 0x7F
        offset = 2
        if length == 126:
            while len(self._buffer) < 4:
                self._buffer += self._read()
            (length,), offset = struct.unpack_from(">H", self._buffer, 2), 4
        elif length == 127:
            while len(self._buffer) < 10:
                self._buffer += self._read()
            (length,), offset = struct.unpack_from(">Q", self._buffer, 2), 10
        while len(self._buffer) < offset + length:
            self._buffer += self._read()
        payload = self._buffer[offset:offset + length]
        self._buffer = self._buffer[offset + length:]
        return payload.decode() if opcode == 1 else None

    def _send_text(self, text: str) -> None:
        payload, mask = text.encode(), os.urandom(4)
        length = len(payload)
        header = bytes([0x81]) + (bytes([0x80 | length]) if length < 126 else
                                  bytes([0x80 | 126]) + struct.pack(">H", length))
        self.sock.sendall(header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))

    def close(self) -> None:
        self.sock.close()
