"""The one module that reaches into rclpy's private parts, each for a reason rclpy's
public API in this Jazzy wheel (rclpy 7.1) gives no way around:

- ``BatchedSpin``: our own wait on a node's entities (rclpy's ``WaitSet`` of its
  implementation, each reader's event handle, a reader's callback type), because the
  executor takes one message per reader per wait;
- ``parameter_overrides`` and ``declared_parameters``: the overrides a node was started
  with, which no public API lists (rclpy ignores one nobody declares without a word);
- the writer of a sample, ``take_with_writer``: rcl's ``rcl_take_serialized_message``
  through ctypes (``MessageInfo`` has no writer here), with rclpy's own libraries.

Everything else of the project uses rclpy's public API; a new rclpy that breaks one of
these breaks it here, and ``tests/test_spin.py`` and ``tests/test_one_author.py`` say so.
"""
from __future__ import annotations

import ctypes
import os
import time
from contextlib import ExitStack
from functools import cache

from rclpy.client import Client
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.service import Service
from rclpy.subscription import Subscription

from .writers import GID_SIZE, TakenWithWriter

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
        # rcl and rcutils: loaded with rclpy's implementation (imported above)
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


@cache
def _taker() -> _Taker:
    return _Taker()


def take_with_writer(subscription: Subscription) -> tuple[bytes, bytes] | None:
    """The next sample of ``subscription`` as (CDR bytes, its writer's GID), or None."""
    return _taker().take(subscription)


def parameter_overrides(node: Node) -> dict[str, Parameter]:
    """The overrides the node was started with, by name (the dict itself: a change to it
    is what the node declares with)."""
    return node._parameter_overrides


def declared_parameters(node: Node) -> dict[str, Parameter]:
    """Every parameter the node has declared, rclpy's own included."""
    return node._parameters


class BatchedSpin:
    """How every node of ours spins (and a ``RosSession``'s nodes): one wait on their
    readers (with the readers' events), services, clients and timers; every message queued
    on a reader, every request and every response taken at once and handed to its
    callback or future; a ready timer or reader event (a match, an incompatible QoS), and
    every ``others_every`` seconds anything else (the writers' events), through rclpy's
    executor; a triggered guard condition wakes the wait, and its callback runs at once. The executor builds a wait set of every entity and takes one
    message per reader per wait, through tasks and generators (a response's future
    completes one pass after it is taken): for nodes that wake for every message of a
    lockstep graph that was most of their CPU, and a service call took 3-4 ms
    (bench/closed_loop.py has the figures).

    A reader's events must be in the wait: DDS signals a reader's data and its status
    changes through one condition, so a pending match kept the wait on the reader
    returning at once until the executor's next pass took the event (and a pass takes one
    thing, which on a busy reader was a message); the recorder, its dozen readers matched
    one after another, spun a core through a graph's whole start-up and shutdown, and
    woke empty five times a step after. A ready event gets executor passes until it is
    taken. A writer's events do not wake the wait and can wait for the periodic pass.
    The events go into our wait set by their handles, not by the handlers'
    ``add_to_wait_set``: that keeps the index on the handler, which the executor's wait
    (resumed from one pass to the next) reads back, so sharing it made the executor take
    events that had not happened (logged as incompatible QoS, policy INVALID).

    ``nodes`` is one node or a list the owner may add to. ``batch_every`` (seconds) is for
    a node off the loop's path that only listens (the recorder): after taking what was
    queued it sleeps that long, so its next wake takes several steps' messages at once
    instead of waking for each of the seven a step sends.
    ``spin(timeout)`` waits at most ``timeout`` seconds (and ``others_every``)."""

    def __init__(self, nodes: Node | list[Node], context=None, others_every: float = 0.1,
                 batch_every: float = 0.0):
        self.nodes = [nodes] if isinstance(nodes, Node) else nodes
        self.context = context if context is not None else self.nodes[0].context
        self.others_every, self.batch_every = others_every, batch_every
        self.executor = SingleThreadedExecutor(context=self.context)
        self.others_at = 0.0

    def __call__(self, timeout: float) -> None:
        nodes = list(self.nodes)
        if not nodes:  # an empty wait set is an error to rcl
            time.sleep(min(timeout, self.others_every))
            return
        for node in nodes:
            self.executor.add_node(node)  # once: it keeps a set
        readers = [reader for node in nodes for reader in node.subscriptions]
        services = [service for node in nodes for service in node.services]
        clients = [client for node in nodes for client in node.clients]
        timers = [timer for node in nodes for timer in node.timers]
        guards = [guard for node in nodes for guard in node.guards]
        # the handles (see the class's docstring); rclpy annotates a subscription's list of
        # event handlers as one handler
        events = [handler._EventHandler__event
                  for reader in readers
                  for handler in reader.event_handlers]  # type: ignore[attr-defined]
        wait_set = _rclpy.WaitSet(len(readers), len(guards), len(timers), len(clients),
                                  len(services), len(events), self.context.handle)
        with ExitStack() as in_use:  # no entity is destroyed while it is waited on
            entities = (*readers, *services, *clients, *timers, *guards)
            # each has a handle, though mypy joins their five classes to object
            for handle in (*(e.handle for e in entities), *events):  # type: ignore[attr-defined]
                in_use.enter_context(handle)
            for reader in readers:
                wait_set.add_subscription(reader.handle)
            for guard in guards:
                wait_set.add_guard_condition(guard.handle)
            for service in services:
                wait_set.add_service(service.handle)
            for client in clients:
                wait_set.add_client(client.handle)
            for timer in timers:
                wait_set.add_timer(timer.handle)
            event_indices = [wait_set.add_event(event) for event in events]
            wait_set.wait(int(min(timeout, self.others_every) * 1e9))
            ready = set(wait_set.get_ready_entities("subscription"))
            for reader in readers:
                if reader.handle.pointer in ready:
                    _take_messages(reader)
            ready_services = set(wait_set.get_ready_entities("service"))
            for service in services:
                if service.handle.pointer in ready_services:
                    _answer_requests(service)
            ready_clients = set(wait_set.get_ready_entities("client"))
            for client in clients:
                if client.handle.pointer in ready_clients:
                    _complete_requests(client)
            now = time.monotonic()
            ready_guards = set(wait_set.get_ready_entities("guard_condition"))
            for guard in guards:  # (the wait took the trigger: the executor will not see it)
                if guard.handle.pointer in ready_guards and guard.callback is not None:
                    guard.callback()
            if (wait_set.get_ready_entities("timer")
                    or any(wait_set.is_ready("event", i) for i in event_indices)
                    or now - self.others_at >= self.others_every):
                self.others_at = now
                self.executor.spin_once(timeout_sec=0)
        if ready and self.batch_every:
            time.sleep(self.batch_every)

    def shutdown(self) -> None:
        self.executor.shutdown()


def _take_messages(reader: Subscription) -> None:
    if isinstance(reader.callback_group, TakenWithWriter):  # callback(data, writer's GID)
        while (taken := take_with_writer(reader)) is not None:
            reader.callback(*taken)
        return
    only_message = reader._callback_type is Subscription.CallbackType.MessageOnly
    while (taken := reader.handle.take_message(reader.msg_type, reader.raw)) is not None:
        reader.callback(*taken[:1] if only_message else taken)


def _answer_requests(service: Service) -> None:
    """As rclpy's executor does, for the synchronous callbacks every service here has."""
    while True:
        # rclpy types srv_type as a bare TypeVar: a service type's Request and Response
        # are unknown to mypy (here and below)
        request, header = service.handle.service_take_request(
            service.srv_type.Request)  # type: ignore[attr-defined]
        if header is None:
            return
        service.send_response(service.callback(
            request, service.srv_type.Response()), header)  # type: ignore[attr-defined]


def _complete_requests(client: Client) -> None:
    """Each response to its future, whose done callbacks then run at once (rclpy's
    executor would schedule them as a task for its next pass)."""
    while True:
        header, response = client.handle.take_response(
            client.srv_type.Response)  # type: ignore[attr-defined]
        if header is None:
            return
        try:
            future = client.get_pending_request(header.request_id.sequence_number)
        except KeyError:  # cancelled
            continue
        future.set_result(response)
