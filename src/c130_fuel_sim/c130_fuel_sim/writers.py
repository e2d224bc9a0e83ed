"""Which writer sent a sample: the DDS writer's GID of every sample a reader takes, and
the node each GID belongs to.

rclpy's ``MessageInfo`` in this Jazzy wheel (rclpy 7.1) carries the source and received
timestamps and the two sequence numbers, not the writer (``publisher_gid`` reached rclpy
only in 2025, ros2/rclpy#1466, on rolling). rcl has it: ``rcl_take_serialized_message``
fills an ``rmw_message_info_t`` whose ``publisher_gid`` is the sample's writer GUID as
Fast DDS received it, the same 16 bytes the graph lists as that writer's
``endpoint_gid`` (``get_publishers_info_by_topic``, with its node's name). We call it
through ctypes on the reader's own rcl handle, for the one reader that needs it (the
plant's valve commands): ``take_with_writer``.

What a GID proves: which DDS writer (of which participant, so which process) the
middleware delivered the sample from; nothing in the message can change it. What it does
not: who that is. Node names are neither unique nor authenticated in ROS 2, and without
DDS Security (this Fast DDS build has none: README, "One author for the valve commands")
any process on the domain can name its node like ours, and one that writes RTPS packets
by hand can claim any GUID.
"""
from __future__ import annotations

import ctypes
import os
from functools import lru_cache

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.subscription import Subscription

#: ``RMW_GID_STORAGE_SIZE`` of this rmw (Jazzy: 16, the DDS GUID).
GID_SIZE = 16
_RCL_RET_OK = 0


class _Allocator(ctypes.Structure):
    _fields_ = [("allocate", ctypes.c_void_p), ("deallocate", ctypes.c_void_p),
                ("reallocate", ctypes.c_void_p), ("zero_allocate", ctypes.c_void_p),
                ("state", ctypes.c_void_p)]


class _SerializedMessage(ctypes.Structure):  # rcutils_uint8_array_t
    _fields_ = [("buffer", ctypes.POINTER(ctypes.c_uint8)), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", _Allocator)]


class _Gid(ctypes.Structure):  # rmw_gid_t
    _fields_ = [("implementation_identifier", ctypes.c_char_p),
                ("data", ctypes.c_uint8 * GID_SIZE)]


class _MessageInfo(ctypes.Structure):  # rmw_message_info_t
    _fields_ = [("source_timestamp", ctypes.c_int64), ("received_timestamp", ctypes.c_int64),
                ("publication_sequence_number", ctypes.c_uint64),
                ("reception_sequence_number", ctypes.c_uint64), ("publisher_gid", _Gid),
                ("from_intra_process", ctypes.c_bool)]


def _loaded(name: str) -> str:
    """The path of a library this process has loaded already (rclpy's wheel finds its
    libraries by rpath, so the dynamic loader would not find them by name)."""
    with open("/proc/self/maps") as maps:
        for line in maps:
            path = line.split()[-1]
            if os.path.basename(path) == name:
                return path
    return name


class _Taker:
    """One serialized-message buffer, grown by rmw as needed, reused for every take."""

    def __init__(self):
        import rclpy._rclpy_pybind11  # noqa: F401  (loads rcl and rcutils)
        self.rcl = ctypes.CDLL(_loaded("librcl.so"))
        rcutils = ctypes.CDLL(_loaded("librcutils.so"))
        rcutils.rcutils_get_default_allocator.restype = _Allocator
        rcutils.rcutils_uint8_array_init.argtypes = [
            ctypes.POINTER(_SerializedMessage), ctypes.c_size_t, ctypes.POINTER(_Allocator)]
        self.rcl.rcl_take_serialized_message.argtypes = [
            ctypes.c_void_p, ctypes.POINTER(_SerializedMessage), ctypes.POINTER(_MessageInfo),
            ctypes.c_void_p]
        self.allocator = rcutils.rcutils_get_default_allocator()
        self.buffer = _SerializedMessage()
        if rcutils.rcutils_uint8_array_init(ctypes.byref(self.buffer), 4096,
                                            ctypes.byref(self.allocator)) != _RCL_RET_OK:
            raise MemoryError("rcutils_uint8_array_init failed")
        self.info = _MessageInfo()

    def take(self, subscription: Subscription) -> tuple[bytes, bytes] | None:
        with subscription.handle:
            if self.rcl.rcl_take_serialized_message(
                    subscription.handle.pointer, ctypes.byref(self.buffer),
                    ctypes.byref(self.info), None) != _RCL_RET_OK:
                return None  # nothing to take (RCL_RET_SUBSCRIPTION_TAKE_FAILED)
        return (ctypes.string_at(self.buffer.buffer, self.buffer.buffer_length),
                bytes(self.info.publisher_gid.data))


@lru_cache(maxsize=None)
def _taker() -> _Taker:
    return _Taker()


def take_with_writer(subscription: Subscription) -> tuple[bytes, bytes] | None:
    """The next sample of ``subscription`` as (CDR bytes, its writer's GID), or None."""
    return _taker().take(subscription)


class TakenWithWriter(ReentrantCallbackGroup):
    """The callback group of a reader whose samples ``node_support.BatchedSpin`` takes
    with their writer (``take_with_writer``) and hands to ``callback(data, gid)``: rclpy's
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
