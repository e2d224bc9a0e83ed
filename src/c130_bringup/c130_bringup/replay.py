"""Republish a bag on its topics, with its /clock, as ``ros2 bag play`` would.

    ros2 run c130_bringup replay runs/paper/03_mpc_sigma0.05_sensor_rho0.5/bag --rate 10

Messages go out as the serialized bytes that were recorded, on each topic with the QoS
the contract gives it, spaced as they were received (divided by ``--rate``; 0 means as
fast as possible). ``--topics`` limits it to some topics. Before it exits it waits (up to
5 s a topic) until every matched subscriber has acknowledged what was sent.
"""
from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException

from c130_fuel_sim import contract

from .bag_reader import Bag
from .cli.messages import message_class
from .processes import wait_for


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
    parser = argparse.ArgumentParser(prog="replay", description=__doc__.splitlines()[0])
    add_arguments(parser)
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
