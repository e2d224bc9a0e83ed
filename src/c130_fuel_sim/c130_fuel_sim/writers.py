"""Which writer sent a sample: the DDS writer's GID of every sample a reader takes, and
the node each GID belongs to.

rclpy's ``MessageInfo`` in this Jazzy wheel (rclpy 7.1) carries the source and received
timestamps and the two sequence numbers, not the writer (``publisher_gid`` reached rclpy
only in 2025, ros2/rclpy#1466, on rolling). rcl has it: ``rcl_take_serialized_message``
fills an ``rmw_message_info_t`` whose ``publisher_gid`` is the sample's writer GUID as
Fast DDS received it, the same 16 bytes the graph lists as that writer's
``endpoint_gid`` (``get_publishers_info_by_topic``, with its node's name). We call it
through ctypes on the reader's own rcl handle, for the one reader that needs it (the
plant's valve commands): ``rclpy_internals.take_with_writer``.

What a GID proves: which DDS writer (of which participant, so which process) the
middleware delivered the sample from; nothing in the message can change it. What it does
not: who that is. Node names are neither unique nor authenticated in ROS 2, and without
DDS Security (this Fast DDS build has none: README, "One author for the valve commands")
any process on the domain can name its node like ours, and one that writes RTPS packets
by hand can claim any GUID.
"""
from __future__ import annotations

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.subscription import Subscription

#: ``RMW_GID_STORAGE_SIZE`` of this rmw (Jazzy: 16, the DDS GUID).
GID_SIZE = 16


class TakenWithWriter(ReentrantCallbackGroup):
    """The callback group of a reader whose samples ``rclpy_internals.BatchedSpin`` takes
    with their writer (``rclpy_internals.take_with_writer``) and hands to ``callback(data, gid)``: rclpy's
    executor must never take one itself (it would drop the writer), so it is told that
    the reader cannot execute. Its event handlers (matches) still run through the
    executor."""

    def can_execute(self, entity) -> bool:
        return not isinstance(entity, Subscription) and super().can_execute(entity)


def node_of(info) -> str:
    """A graph endpoint's node, as ``ros2 node list`` names it (``/ns/name``)."""
    return f"{info.node_namespace.rstrip('/')}/{info.node_name}"


def full_name(name: str) -> str:
    """``/mpc`` for ``mpc`` or ``/mpc``: a node name as ``node_of`` gives it."""
    return name if name.startswith("/") else f"/{name}"


def writers_of(node, topic: str) -> dict[bytes, str]:
    """Every writer of ``topic`` the node's graph knows now with its node: GID -> node. A
    writer whose node has not reached the graph yet (DDS discovers the writer first and
    learns its node's name a moment later, ``_NODE_NAME_UNKNOWN_``) is not listed."""
    return {bytes(info.endpoint_gid)[:GID_SIZE]: node_of(info)
            for info in node.get_publishers_info_by_topic(topic)
            if not info.node_name.startswith("_NODE_NAME_UNKNOWN")}
