"""The node the graph verbs look through, as ros2cli's ``DirectNode``: hidden
(``_ros2cli_<pid>``), no parameter services, gone when the verb ends.

There is no ros2 daemon here that already knows the graph, so each verb discovers it
afresh: a list waits until the graph has shown nothing new for ``SETTLE_TIME``, at most
``--spin-time``, and a verb given a topic or a node looks for it until it is there, up to
``LOOKUP_TIMEOUT``. A fixed wait (ros2cli's 0.5 s without its daemon) showed 4 of a
bringup's 7 nodes, a different 4 each time: the participants that missed this one's first
announcements are found at their next, up to half a second later, and later still on a
loaded machine.
"""
from __future__ import annotations

import argparse
import os
import signal
import time
from collections.abc import Callable
from contextlib import contextmanager

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.expand_topic_name import expand_topic_name
from rclpy.node import HIDDEN_NODE_PREFIX
from rclpy.parameter import Parameter
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSPresetProfiles, QoSReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from c130_bringup.graph.processes import wait_for

NODE_NAME_PREFIX = "_ros2cli"
#: How long a verb looks for the topic or node it was given before it says it is not there.
LOOKUP_TIMEOUT = 3.0
#: The most a verb waits for discovery to settle, unless --spin-time says otherwise.
DEFAULT_SPIN_TIME = LOOKUP_TIMEOUT
#: Discovery has settled once the graph has shown nothing new for this long: two of the
#: periods at which every participant announces itself (ros2_ws/fastdds.xml, 0.5 s), so a
#: participant missed at one announcement is found at the next. Over 60 looks at a live
#: bringup (7 nodes) on two shared cores at load 7-9, a fixed 0.5 s missed nodes 14 times;
#: the last node came up to 1.24 s after the first look, after silences of up to 1.18 s;
#: waiting for 0.5 s of silence cut 5 lists short, 0.75 s 2, 1 s 1 (in 1.3 s, median).
SETTLE_TIME = 1.0
_POLL = 0.05


def add_discovery_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--spin-time", type=float, default=DEFAULT_SPIN_TIME,
                        help="The most seconds to wait for discovery (there is no daemon "
                        "here that already knows the graph): the verb goes on once the "
                        f"graph has shown nothing new for {SETTLE_TIME:g} s, or after this "
                        f"long (default: {DEFAULT_SPIN_TIME:g})")
    parser.add_argument("--no-daemon", action="store_true",
                        help="Do not spawn nor use an already running daemon (there is none "
                        "here: accepted for scripts)")
    parser.add_argument("--use-sim-time", action="store_true",
                        help="Enable ROS simulation time")


def _terminated(*_) -> None:
    raise ExternalShutdownException()


@contextmanager
def cli_node(args, name: str | None = None):
    """The verb's node, named ``name`` or hidden; destroyed, and rclpy shut down, after.

    Ctrl-C raises KeyboardInterrupt and SIGTERM ExternalShutdownException wherever the
    verb is (rclpy's own handlers would shut the context down under a verb that is looking
    at the graph, and it would fail on the dead context instead of ending quietly)."""
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    previous = signal.signal(signal.SIGTERM, _terminated)
    node = rclpy.create_node(
        name or f"{NODE_NAME_PREFIX}_{os.getpid()}", start_parameter_services=False,
        parameter_overrides=[Parameter(
            "use_sim_time", value=bool(getattr(args, "use_sim_time", False)))])
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        signal.signal(signal.SIGTERM, previous)


def graph_view(node) -> tuple:
    """What discovery has shown ``node`` so far: the nodes, the topics with their types and
    the nodes of their endpoints (an endpoint's node is named a moment after the endpoint
    is found), and the services."""
    topics = sorted((name, tuple(types)) for name, types in node.get_topic_names_and_types())
    endpoints = [sorted((info.node_namespace, info.node_name) for info in
                        node.get_publishers_info_by_topic(name)
                        + node.get_subscriptions_info_by_topic(name)) for name, _ in topics]
    return (sorted(node.get_node_names_and_namespaces()), topics, endpoints,
            sorted((name, tuple(types)) for name, types in node.get_service_names_and_types()))


def settle(look: Callable[[], object], quiet: float, timeout: float,
           done: Callable[[], bool] = lambda: False, poll: float = _POLL) -> bool:
    """Poll ``look()`` until what it returns has not changed for ``quiet`` seconds (True),
    or ``done()`` (True), or ``timeout`` seconds have passed (False)."""
    start = time.monotonic()
    seen, since = look(), start
    while not done():
        now = time.monotonic()
        if now - since >= quiet:
            return True
        if now - start >= timeout:
            return False
        time.sleep(min(poll, max(0.0, start + timeout - now)))
        view = look()
        if view != seen:
            seen, since = view, time.monotonic()
    return True


def discover(node, args, found: Callable[[], bool] = lambda: False) -> None:
    """Let discovery run until ``found()``, or until it has settled (``SETTLE_TIME``), at
    most ``--spin-time``: what a list shows is what was found by then."""
    settle(lambda: graph_view(node), SETTLE_TIME, args.spin_time, found)


def topic_name(node, name: str) -> str:
    """The absolute name of ``name`` ('fuel/levels' is '/fuel/levels'); RuntimeError for
    one that is no topic name."""
    try:
        return expand_topic_name(name, node.get_name(), node.get_namespace())
    except ValueError as err:
        raise RuntimeError(str(err)) from None


def topic_types(node, name: str, include_hidden: bool = True) -> list[str]:
    for topic, types in node.get_topic_names_and_types():
        if topic == name and (include_hidden or not topic_or_service_is_hidden(topic)):
            return types
    return []


def find_topic(node, name: str, timeout: float = LOOKUP_TIMEOUT) -> list[str]:
    """The types of topic ``name`` once the graph shows it (empty: not within
    ``timeout``)."""
    wait_for(lambda: bool(topic_types(node, name)), timeout, _POLL)
    return topic_types(node, name)


def node_names(node, include_hidden: bool = False) -> list[str]:
    """Full names of the nodes in the graph, sorted ('/plant'; our own node is hidden)."""
    return sorted(namespace.rstrip("/") + "/" + name
                  for name, namespace in node.get_node_names_and_namespaces()
                  if include_hidden or (name and not name.startswith(HIDDEN_NODE_PREFIX)))


def absolute_node_name(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def split_node_name(full_name: str) -> tuple[str, str]:
    """('plant', '/') from '/plant'; ('plant', '/ns') from '/ns/plant'."""
    namespace, _, name = full_name.rpartition("/")
    return name, namespace or "/"


def find_node(node, name: str, timeout: float = LOOKUP_TIMEOUT,
              include_hidden: bool = False) -> bool:
    return wait_for(lambda: name in node_names(node, include_hidden), timeout, _POLL)


def add_qos_arguments(parser: argparse.ArgumentParser, verb: str, default_profile: str) -> None:
    """ros2topic's QoS flags: a preset, and each policy to override it with."""
    parser.add_argument("--qos-profile", choices=QoSPresetProfiles.short_keys(),
                        default=default_profile,
                        help=f"Quality of service preset profile to {verb} with "
                        f"(default: {default_profile})")
    parser.add_argument("--qos-depth", metavar="N", type=int,
                        help=f"Queue size setting to {verb} with (overrides depth value of "
                        "--qos-profile option)")
    parser.add_argument("--qos-history", choices=QoSHistoryPolicy.short_keys(),
                        help=f"History of samples setting to {verb} with (overrides history "
                        "value of --qos-profile option)")
    parser.add_argument("--qos-reliability", choices=QoSReliabilityPolicy.short_keys(),
                        help=f"Quality of service reliability setting to {verb} with "
                        "(overrides reliability value of --qos-profile option)")
    parser.add_argument("--qos-durability", choices=QoSDurabilityPolicy.short_keys(),
                        help=f"Quality of service durability setting to {verb} with "
                        "(overrides durability value of --qos-profile option)")


def overrides_qos(args) -> bool:
    return any(getattr(args, f"qos_{policy}") is not None
               for policy in ("depth", "history", "reliability", "durability"))


def qos_from_arguments(args):
    """The preset ``--qos-profile`` with each policy flag given applied to it."""
    profile = QoSPresetProfiles.get_from_short_key(args.qos_profile)
    if args.qos_history:
        profile.history = QoSHistoryPolicy.get_from_short_key(args.qos_history)
    if args.qos_reliability:
        profile.reliability = QoSReliabilityPolicy.get_from_short_key(args.qos_reliability)
    if args.qos_durability:
        profile.durability = QoSDurabilityPolicy.get_from_short_key(args.qos_durability)
    if args.qos_depth is not None and args.qos_depth >= 0:
        profile.depth = args.qos_depth
    elif profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL and profile.depth == 0:
        profile.depth = 1
    return profile
