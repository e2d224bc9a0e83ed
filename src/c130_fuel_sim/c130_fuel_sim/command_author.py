"""Whose valve commands the plant takes (its ``command_author`` parameter).

Each command's writer is the DDS writer it came from (``rclpy_internals.take_with_writer``), and
the graph names that writer's node. With an author named, the author's commands are
taken and every other writer's are refused, counted per writer; with none, every command
is taken (and the plant marks a trial contested when several writers were matched). A
writer's node can reach the graph a moment after its first sample: commands wait, in
order, until their writer is named, for at most ``UNNAMED_S`` (then it is a stranger).
"""
from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from . import protocol
from .writers import full_name, writers_of

#: Seconds a command waits for the graph to name its writer's node before the writer is
#: taken for a stranger (DDS discovers a writer a moment before it learns its node).
UNNAMED_S = 5.0


class CommandAuthor:
    def __init__(self, node: Node, take: Callable[[JointState, bytes], None],
                 refuse: Callable[[str], None], name: str = ""):
        """``take(command, writer's GID)`` gets every command that counts, in order;
        ``refuse(writer)`` is told of every one that does not."""
        self.node, self.take, self.refuse = node, take, refuse
        self.name = full_name(name) if name else ""
        self.writers: dict[bytes, str] = {}   # command writers' GIDs -> their nodes
        self.waiting: list[tuple[bytes, bytes]] = []  # commands whose writer is not named yet
        self.waiting_since = 0.0
        self.timer = None

    def name_author(self, name: str) -> None:
        """``name``'s commands count from now on ('': anyone's)."""
        self.name = full_name(name) if name else ""

    def graph_changed(self) -> None:
        """A command writer came or went: learn the writers' nodes again."""
        self.writers = writers_of(self.node, protocol.VALVE_CMD)

    def on_sample(self, data: bytes, gid: bytes) -> None:
        """A command as its writer sent it (CDR bytes and the writer's GID)."""
        if not self.name:
            self.take(deserialize_message(data, JointState), gid)
            return
        self.waiting.append((data, gid))
        self._place()

    def _place(self) -> None:
        """Each waiting command, in order, once the graph names its writer."""
        if self.waiting and self.timer is None:
            self.waiting_since = time.monotonic()
        while self.waiting:
            data, gid = self.waiting[0]
            if gid not in self.writers:
                self.writers.update(writers_of(self.node, protocol.VALVE_CMD))
            writer = self.writers.get(gid)
            if writer is None and time.monotonic() - self.waiting_since < UNNAMED_S:
                if self.timer is None:
                    self.timer = self.node.create_timer(0.01, self._place)
                return
            self.waiting.pop(0)
            if writer == self.name:
                self.take(deserialize_message(data, JointState), gid)
            else:
                self.refuse(writer or f"an unnamed writer {gid.hex()}")
            self.waiting_since = time.monotonic()
        if self.timer is not None:
            self.node.destroy_timer(self.timer)
            self.timer = None
