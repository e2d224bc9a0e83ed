"""What every node of the project shares: parameters declared from one table, and a
``main`` that turns a bad parameter into one line on stderr and exit code 2.

rclpy already refuses a wrong type or an out-of-range number when a parameter is
declared or set; this module adds choices for strings and element ranges for arrays,
applies the same checks to run-time ``set_parameters`` calls, and words every refusal
as a sentence that names the parameter and what it may be.
"""
from __future__ import annotations

import atexit
import os
import signal
import sys
import threading
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Any, Callable, NoReturn

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.client import Client
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import (
    InvalidHandle,
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.service import Service
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.utilities import remove_ros_args

from . import helptext, protocol
from .parameters import Param, ParameterError
from .writers import TakenWithWriter, take_with_writer


def descriptor(param: Param) -> ParameterDescriptor:
    """The descriptor ``ros2 param describe`` shows: meaning, constraints and ranges."""
    described = ParameterDescriptor(description=param.description,
                                    additional_constraints=param.allowed())
    if param.bounds and not isinstance(param.default, (list, tuple)):
        low, high = param.bounds
        if param.integral:
            described.integer_range = [IntegerRange(from_value=int(low), to_value=int(high),
                                                    step=1)]
        else:
            described.floating_point_range = [FloatingPointRange(
                from_value=float(low), to_value=float(high), step=0.0)]
    return described


_ROS_OWNED_PARAMETERS = {"use_sim_time", "start_type_description_service"}
#: The standard ``qos_overrides./topic.publisher|subscription.<policy>`` parameters, which
#: rclpy declares itself for every entity created with overriding options.
QOS_OVERRIDE_PREFIX = "qos_overrides."


#: How long in all a stopping node waits for its reliable readers to acknowledge what it
#: sent (a reader that died unseen would otherwise hold it up to each publisher's wait).
DELIVERY_GRACE_S = 1.0


class ContractNode(Node):
    """A node whose publishers and subscriptions on the contract's topics accept the
    standard QoS overrides (history, depth, reliability), as users of any node expect, and
    that delivers what it has published before it goes."""

    def destroy_node(self):
        """Wait (briefly) until every matched reliable reader has acknowledged our samples:
        a controller stopped right after a trial's last step otherwise took its last
        decision with it, before the recorder had it (seen in CI)."""
        deadline = time.monotonic() + DELIVERY_GRACE_S
        for publisher in list(self.publishers):
            left = deadline - time.monotonic()
            if left <= 0:
                break
            try:
                publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
            except Exception:  # a context already torn down: nothing more can be sent
                break
        return super().destroy_node()

    def create_publisher(self, msg_type, topic, *args, **kwargs):
        return super().create_publisher(msg_type, topic, *args, **_overridable(topic, kwargs))

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        if (topic in protocol.CONTRACT_TOPICS and isinstance(qos_profile, QoSProfile)
                and qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL):
            kwargs.setdefault("event_callbacks", SubscriptionEventCallbacks(
                incompatible_qos=lambda _: self._refused_publishers(topic)))
        return super().create_subscription(msg_type, topic, callback, qos_profile,
                                           **_overridable(topic, kwargs))

    def _refused_publishers(self, topic: str, tries: int = 10) -> None:
        """One clear line naming who is refused: this reader needs what was published
        before it joined (transient local), which a volatile publisher does not keep. The
        publisher's node name may reach the graph a moment after the refusal: look again."""
        offenders = sorted({f"{p.node_namespace.rstrip('/')}/{p.node_name}"
                            for p in self.get_publishers_info_by_topic(topic)
                            if p.qos_profile.durability == DurabilityPolicy.VOLATILE
                            and not p.node_name.startswith("_NODE_NAME_UNKNOWN")})
        if not offenders and tries > 0:
            timer = self.create_timer(0.3, lambda: (self.destroy_timer(timer),
                                                    self._refused_publishers(topic, tries - 1)))
            return
        self.get_logger().error(
            f"{topic}: refused the volatile publisher of {', '.join(offenders) or 'a node'}; "
            "this node reads the topic transient local, to get what was published before it "
            "joined: publish it with durability transient_local (contract.py)")


def _overridable(topic: str, kwargs: dict) -> dict:
    if topic in protocol.CONTRACT_TOPICS:  # not rclpy's own (/rosout, /parameter_events)
        kwargs.setdefault("qos_overriding_options", QoSOverridingOptions.with_default_policies())
    return kwargs


def check_qos_overrides(node: Node) -> None:
    """ParameterError for a QoS override that names no publisher or subscription of the
    node (rclpy would ignore it without a word)."""
    unused = sorted(name for name in node._parameter_overrides
                    if name.startswith(QOS_OVERRIDE_PREFIX) and not node.has_parameter(name))
    if unused:
        known = sorted(name for name in node._parameters if name.startswith(QOS_OVERRIDE_PREFIX))
        raise ParameterError(f"unknown parameter '{unused[0]}'; this node's QoS overrides are "
                             + ", ".join(known))


def declare_params(node: Node, table: tuple[Param, ...]) -> dict[str, Any]:
    """Declare the table on ``node``, validate every value, and keep validating run-time
    changes. Returns the start-up values by name; raises ParameterError."""
    by_name = {p.name: p for p in table}
    # rclpy silently ignores overrides nobody declares; a misspelt key in a params file
    # would leave the node running on a default, so refuse it. (No public API lists them.)
    unknown = sorted(name for name in set(node._parameter_overrides) - set(by_name)
                     - _ROS_OWNED_PARAMETERS if not name.startswith(QOS_OVERRIDE_PREFIX))
    if unknown:
        raise ParameterError(f"unknown parameter '{unknown[0]}'; this node takes "
                             + ", ".join(sorted(by_name)))
    for param in table:
        _widen_override(node, param)
        try:
            node.declare_parameter(param.name, param.default, descriptor(param))
        except InvalidParameterTypeException as err:
            raise ParameterError(f"parameter '{param.name}' has the wrong type ({err}); "
                                 f"it must be {param.allowed()}") from None
        except (InvalidParameterValueException, ParameterException):
            value = node._parameter_overrides[param.name].value
            raise ParameterError(f"parameter '{param.name}' is {value!r}; "
                                 f"it must be {param.allowed()}") from None
    values = {p.name: node.get_parameter(p.name).value for p in table}
    for param in table:
        param.check(values[param.name])

    def on_set(parameters) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name in by_name:
                try:
                    by_name[parameter.name].check(parameter.value)
                except ParameterError as err:
                    return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


def _widen_override(node: Node, param: Param) -> None:
    """Let ``-p noise_sigma:=0`` mean 0.0 and ``-p fault:=2`` the fault '2': YAML and the
    command line write a whole number without a point or quotes, and rclpy would refuse an
    INTEGER for a DOUBLE or a STRING parameter (``Param.coerce``)."""
    override = node._parameter_overrides.get(param.name)
    if override is None or override.type_ not in (Parameter.Type.INTEGER,
                                                   Parameter.Type.INTEGER_ARRAY):
        return
    value = param.coerce(list(override.value) if override.type_ == Parameter.Type.INTEGER_ARRAY
                         else override.value)
    if value != override.value or type(value) is not type(override.value):
        node._parameter_overrides[param.name] = Parameter(param.name, value=value)


def build_node(make_node: Callable[[], Node], name: str) -> Node:
    """``make_node()``, or, on a ParameterError, its sentence on stderr and exit code 2."""
    try:
        node = make_node()
        check_qos_overrides(node)
        return node
    except ParameterError as err:
        print(f"[{name}] {err}", file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(2)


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
        events = [handler._EventHandler__event  # the handle: see the class's docstring
                  for reader in readers for handler in reader.event_handlers]
        wait_set = _rclpy.WaitSet(len(readers), len(guards), len(timers), len(clients),
                                  len(services), len(events), self.context.handle)
        with ExitStack() as in_use:  # no entity is destroyed while it is waited on
            for handle in (*(e.handle for e in (*readers, *services, *clients, *timers,
                                                *guards)), *events):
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
        request, header = service.handle.service_take_request(service.srv_type.Request)
        if header is None:
            return
        service.send_response(service.callback(request, service.srv_type.Response()), header)


def _complete_requests(client: Client) -> None:
    """Each response to its future, whose done callbacks then run at once (rclpy's
    executor would schedule them as a task for its next pass)."""
    while True:
        header, response = client.handle.take_response(client.srv_type.Response)
        if header is None:
            return
        try:
            future = client.get_pending_request(header.request_id.sequence_number)
        except KeyError:  # cancelled
            continue
        future.set_result(response)


def run_node(make_node: Callable[[], Node], name: str, args=None,
             before_stop: Callable[[Node, BatchedSpin], None] | None = None,
             batch_every: float = 0.0, *, about: str = "",
             table: tuple[Param, ...] = ()) -> None:
    """The body of every executable's ``main``: build, spin, and on Ctrl-C or SIGTERM stop
    without a traceback, after ``before_stop(node, spin)`` (the recorder takes what DDS
    has delivered) and after delivering what was published; a ParameterError exits 2 with
    its sentence. ``-h``/``--help`` (outside ``--ros-args``) prints ``about`` and the
    parameter ``table`` and exits 0 instead of starting the node.

    The stop signals only set a flag: rclpy's own handlers would shut the context down at
    once, and a publisher of a dead context can no longer wait for its readers'
    acknowledgements (``ContractNode.destroy_node``).

    Once the node is gone and the context shut down the process ends at once
    (``_end_process``)."""
    exit_if_help(args, about, table)
    stop = []
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    node = build_node(make_node, name)
    _wake_on_stop_signals(node)
    spin = BatchedSpin(node, batch_every=batch_every)
    try:
        while not stop:
            spin(0.1)
        if before_stop is not None:
            before_stop(node, spin)
    finally:
        spin.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    _end_process()


def exit_if_help(args, about: str, table: tuple[Param, ...]) -> None:
    """``--help`` among the arguments that are not ROS's: what the node does and its
    parameters on stdout, exit 0 (rclpy would ignore the flag and start the node). The
    usage names the executable as ``ros2 run`` finds it (``<prefix>/lib/<pkg>/<exe>``),
    with the arguments it was given (the generic controller's NAME)."""
    argv = list(sys.argv if args is None else args)
    given = remove_ros_args(argv)[1:]
    if not {"-h", "--help"} & set(given):
        return
    exe = Path(argv[0]) if argv else Path("node")
    prog = " ".join([f"ros2 run {exe.parent.name} {exe.name}" if exe.parent.name else exe.name,
                     *(arg for arg in given if not arg.startswith("-"))])
    print(helptext.node_help(prog, about, table), end="")
    sys.exit(0)


def _wake_on_stop_signals(node: Node) -> None:
    """A stop signal wakes the node's wait at once. Its Python handler runs only when the
    wait returns, up to its timeout (0.1 s) later, and every stop (a graph's shutdown, a
    change of controller) waited for that: the signal's byte on the wakeup fd is relayed
    by a thread to a guard condition in the wait."""
    woken, wake = os.pipe()
    os.set_blocking(wake, False)
    signal.set_wakeup_fd(wake)
    guard = node.create_guard_condition(lambda: None)

    def relay() -> None:
        while os.read(woken, 1):
            try:
                guard.trigger()
            except InvalidHandle:  # the node is gone: nothing left to wake
                return
    threading.Thread(target=relay, name="stop_signals", daemon=True).start()


def _end_process() -> NoReturn:
    """Exit 0 without the interpreter's teardown. Python's freeing of every module and
    the middleware libraries' static destructors (one sleeps 100 ms) took 0.2-0.3 s
    after a node had stopped, which every stop waited for: a graph's shutdown, a change
    of controller. What a teardown would do that matters is done: the node destroyed,
    the context (and its log files) shut down; exit handlers run and stdio is flushed."""
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
