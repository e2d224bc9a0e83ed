"""Republish a bag on its topics, with its /clock, as ``ros2 bag play`` would; or, with
``--live``, play it into the live view (Foxglove and the page) without ROS.

    ros2 run c130_bringup replay runs/paper/03_mpc_sigma0.05_sensor_rho0.5/bag --rate 10
    ros2 run c130_bringup replay runs/paper/03_mpc_sigma0.05_sensor_rho0.5/bag --live --rate 4

Messages go out as the serialized bytes that were recorded, on each topic with the QoS
the contract gives it, spaced as they were received (divided by ``--rate``; 0 means as
fast as possible). ``--topics`` limits it to some topics. Before it exits it waits (up to
5 s a topic) until every matched subscriber has acknowledged what was sent.

``--live`` serves the bag as the live node serves a graph (``live_view``: the Foxglove
WebSocket on ``--port``, the page on ``--http-port``), spaced by the messages' sim-time
stamps: ``--rate`` is sim seconds per wall second (a lockstep campaign was recorded far
faster than anyone can watch). Once the bag is played it keeps serving until Ctrl-C
(or ``--linger`` seconds), so the last trial stays on the screen.
"""
from __future__ import annotations

import argparse
import signal
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException

from c130_bringup.bags.reader import Bag
from c130_bringup.cli.messages import message_class
from c130_bringup.graph.processes import wait_for
from c130_bringup.live import server
from c130_fuel_sim import cdr, contract, helptext, protocol


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """replay's arguments (``ros2 bag play`` takes the same)."""
    parser.add_argument("bag", help="a bag directory")
    parser.add_argument("-r", "--rate", type=float, default=1.0,
                        help="speed-up (0: no waiting)")
    parser.add_argument("--topics", nargs="+", help="only these topics")
    parser.add_argument("--wait-for-subscribers", type=float, default=1.0, metavar="S",
                        help="how long to wait for a subscriber to match a topic before its "
                        "first message goes out (discovery takes a moment)")


def main(argv=None):
    parser = argparse.ArgumentParser(prog="replay", description=helptext.summary(__doc__))
    add_arguments(parser)
    live = parser.add_argument_group("the live view (--live)")
    live.add_argument("--live", action="store_true", help="play into the live view (Foxglove "
                      "WebSocket and the page) instead of onto DDS, spaced by sim time")
    defaults = {p.name: p.default for p in server.PARAMETERS}
    live.add_argument("--address", default=defaults["address"])
    live.add_argument("--port", type=int, default=defaults["port"],
                      help=f"the Foxglove WebSocket port (default {defaults['port']})")
    live.add_argument("--http-port", type=int, default=defaults["http_port"],
                      help=f"the page's port (default {defaults['http_port']})")
    live.add_argument("--linger", type=float, default=None, metavar="S",
                      help="seconds to keep serving once played (default: until Ctrl-C)")
    error = play(parser.parse_args(sys.argv[1:] if argv is None else argv))
    if error:
        parser.error(error)


def play(args) -> str | None:
    """Republish the bag ``args`` names; a sentence if it cannot."""
    if args.rate < 0:
        return "--rate must be >= 0"
    try:
        bag = Bag(args.bag)
    except FileNotFoundError as err:
        return str(err)
    if getattr(args, "live", False):  # replay's own flag (ros2 bag play has none)
        sys.exit(play_live(bag, args))
    rclpy.init()
    node = rclpy.create_node("replay")
    publishers, sent, first_log, started = {}, 0, None, time.monotonic()
    try:
        for item in bag.raw_messages(args.topics):
            if item.topic not in publishers:
                qos = contract.TOPICS.get(item.topic, (None, contract.STREAM_QOS))[1]
                publisher = node.create_publisher(message_class(item.type_name), item.topic, qos)
                wait_for(lambda publisher=publisher: publisher.get_subscription_count() > 0,
                         args.wait_for_subscribers)
                publishers[item.topic] = publisher
            if args.rate > 0:
                first_log = item.log_time_ns if first_log is None else first_log
                due = started + (item.log_time_ns - first_log) / 1e9 / args.rate
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            publishers[item.topic].publish(item.data)
            sent += 1
        for publisher in publishers.values():  # our process must outlive the deliveries
            publisher.wait_for_all_acked(Duration(seconds=5))
        print(f"replay: {sent} messages on {len(publishers)} topics"
              + ("" if bag.complete else " (the file was not finished: read to its last chunk)"))
    except (KeyboardInterrupt, ExternalShutdownException):
        print(f"replay: interrupted after {sent} messages", file=sys.stderr)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def play_live(bag: Bag, args) -> int:
    """The bag into a ``LiveView``, spaced by sim time over ``args.rate``."""
    for name, value in (("port", args.port), ("http_port", args.http_port)):
        if not 0 <= value <= 65535:
            print(f"replay: --{name.replace('_', '-')} {value} is not a port", file=sys.stderr)
            return 2
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    try:
        view = server.LiveView(dict(protocol.TOPIC_TYPES), args.address, args.port,
                                  args.http_port)
    except server.ParameterError as err:
        print(f"replay: {err}", file=sys.stderr)
        return 2
    ws_url, page_url = view.urls(args.address)
    print(f"replay: Foxglove WebSocket on {ws_url}, the page on {page_url}", flush=True)
    sent, first, latest, started = 0, None, 0, time.monotonic()
    try:
        for item in bag.raw_messages(args.topics):
            if stop:
                break
            if item.topic not in view.channels:
                view.add_channel(item.topic, item.type_name)
            stamp = cdr.stamp_ns(item.data)
            if args.rate > 0 and stamp > latest:  # a stamp behind the newest waits for nothing
                latest = stamp
                first = stamp if first is None else first
                delay = started + (stamp - first) / 1e9 / args.rate - time.monotonic()
                while delay > 0 and not stop:
                    time.sleep(min(delay, 0.1))
                    delay = started + (stamp - first) / 1e9 / args.rate - time.monotonic()
            view.put(item.topic, item.data)
            sent += 1
        print(f"replay: {sent} messages into the live view"
              + ("" if bag.complete else " (the file was not finished: read to its last chunk)")
              + ("" if stop else "; serving until Ctrl-C" if args.linger is None
                 else f"; serving {args.linger:g} s more"), flush=True)
        until = None if args.linger is None else time.monotonic() + args.linger
        while not stop and (until is None or time.monotonic() < until):
            time.sleep(0.1)
    finally:
        view.close()
    return 0
