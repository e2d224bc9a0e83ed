"""``ros2 topic list | echo | hz | info | pub``, as ros2topic has them (its flags, output
and error words; no ``bw``, ``delay``, ``find`` or ``type``)."""
from __future__ import annotations

import argparse
import sys
import time

import yaml
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import (
    QoSDurabilityPolicy,
    QoSPresetProfiles,
    QoSReliabilityPolicy,
    qos_profile_sensor_data,
)
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from c130_bringup.cli import Verb
from c130_bringup.cli.discovery import (
    LOOKUP_TIMEOUT,
    add_discovery_arguments,
    add_qos_arguments,
    cli_node,
    discover,
    find_topic,
    overrides_qos,
    qos_from_arguments,
    topic_name,
)
from c130_bringup.cli.messages import (
    DEFAULT_TRUNCATE_LENGTH,
    is_message,
    message_class,
    message_to_yaml,
    set_message_fields,
)
from c130_bringup.cli.rates import DEFAULT_WINDOW_SIZE, TopicHz
from c130_bringup.graph.processes import wait_for


def _int_from(minimum: int, words: str):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = minimum - 1
        if value < minimum:
            raise argparse.ArgumentTypeError(f"value must be a {words} integer")
        return value
    return parse


positive_int = _int_from(1, "positive")
nonnegative_int = _int_from(0, "non-negative")


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError("Expects a floating point number") from None
    if value <= 0.0:
        raise argparse.ArgumentTypeError("Value must be positive")
    return value


def _spin_until(node, done, timeout: float | None = None) -> None:
    """Spin ``node`` until ``done()`` or ``timeout`` seconds (None: until interrupted)."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    deadline = None if timeout is None else time.monotonic() + timeout
    try:
        while not done() and (deadline is None or time.monotonic() < deadline):
            executor.spin_once(timeout_sec=0.1 if deadline is None else
                               max(0.0, min(0.1, deadline - time.monotonic())))
    finally:
        executor.shutdown()


def _lookup_timeout(args) -> float:
    return max(args.spin_time, LOOKUP_TIMEOUT)


# --- list ---------------------------------------------------------------------------------
def add_list_arguments(parser) -> None:
    add_discovery_arguments(parser)
    parser.add_argument("-t", "--show-types", action="store_true",
                        help="Additionally show the topic type")
    parser.add_argument("-c", "--count-topics", action="store_true",
                        help="Only display the number of topics discovered")
    parser.add_argument("--include-hidden-topics", action="store_true",
                        help="Consider hidden topics as well")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="List full details about each topic")


def _endpoint_lines(found, counts, kind: str) -> str:
    lines = [f"{'Published' if kind == 'publisher' else 'Subscribed'} topics:"]
    for name, types in found:
        count = counts[name][0 if kind == "publisher" else 1]
        if count:
            lines.append(f" * {name} [{', '.join(types)}] {count} {kind}"
                         + ("s" if count > 1 else ""))
    return "\n".join(lines) + "\n"


def list_topics(args):
    with cli_node(args) as node:
        discover(node, args)
        found = sorted((name, types) for name, types in node.get_topic_names_and_types()
                       if args.include_hidden_topics or not topic_or_service_is_hidden(name))
        counts = {name: (node.count_publishers(name), node.count_subscribers(name))
                  for name, _ in found}
    if args.count_topics:
        print(len(found))
    elif args.verbose:
        print(_endpoint_lines(found, counts, "publisher"))
        print(_endpoint_lines(found, counts, "subscriber"))
    else:
        for name, types in found:
            print(name + (f" [{', '.join(types)}]" if args.show_types else ""))


# --- echo ---------------------------------------------------------------------------------
def add_echo_arguments(parser) -> None:
    parser.add_argument("topic_name", help="Name of the ROS topic to listen to (e.g. "
                        "'/fuel/levels')")
    parser.add_argument("message_type", nargs="?", help="Type of the ROS message (e.g. "
                        "'sensor_msgs/msg/JointState')")
    add_qos_arguments(parser, "subscribe", "sensor_data")
    parser.add_argument("--field", help="Echo a selected field of a message. Use '.' to "
                        "select sub-fields, e.g. 'header.stamp'")
    parser.add_argument("-f", "--full-length", action="store_true",
                        help="Output all elements for arrays, bytes, and strings longer than "
                        "--truncate-length")
    parser.add_argument("-l", "--truncate-length", type=nonnegative_int,
                        default=DEFAULT_TRUNCATE_LENGTH,
                        help="The length to truncate arrays, bytes, and strings to "
                        f"(default: {DEFAULT_TRUNCATE_LENGTH})")
    parser.add_argument("--no-arr", action="store_true", help="Don't print array fields")
    parser.add_argument("--no-str", action="store_true", help="Don't print string fields")
    parser.add_argument("--flow-style", action="store_true",
                        help="Print collections in the flow style")
    parser.add_argument("--once", action="store_true",
                        help="Print the first message received and then exit.")
    parser.add_argument("--timeout", metavar="N", type=positive_float,
                        help="Set a timeout in seconds for waiting")
    add_discovery_arguments(parser)


def echo_qos(node, name: str, args):
    """ros2topic's choice: the flags if any is given; otherwise sensor_data, made
    reliable when every publisher is and transient local when every one is (so what a
    transient-local writer keeps for late joiners is delivered)."""
    if overrides_qos(args):
        return qos_from_arguments(args)
    profile = QoSPresetProfiles.get_from_short_key(args.qos_profile)
    offered = [info.qos_profile for info in node.get_publishers_info_by_topic(name)]
    if not offered:
        return profile
    for policy, strong, weak in (
            ("reliability", QoSReliabilityPolicy.RELIABLE, QoSReliabilityPolicy.BEST_EFFORT),
            ("durability", QoSDurabilityPolicy.TRANSIENT_LOCAL, QoSDurabilityPolicy.VOLATILE)):
        offering = sum(getattr(q, policy) == strong for q in offered)
        if 0 < offering < len(offered):
            print(f"Some, but not all, publishers are offering QoS{type(strong).__name__}."
                  f"{strong.name}. Falling back to QoS{type(weak).__name__}.{weak.name} as it "
                  "will connect to all publishers")
        setattr(profile, policy, strong if offering == len(offered) else weak)
    return profile


def _topic_class(node, name: str, args, verb: str):
    """The message class of topic ``name``, once the graph shows it; RuntimeError with
    ros2topic's words otherwise."""
    types = find_topic(node, name, _lookup_timeout(args))
    if not types:
        print(f"WARNING: topic [{name}] does not appear to be published yet")
        raise RuntimeError("Could not determine the type for the passed topic")
    if len(types) > 1:
        raise RuntimeError(f"Cannot {verb} topic '{name}', as it contains more than one "
                           f"type: [{', '.join(types)}]")
    try:
        return message_class(types[0])
    except ValueError:
        raise RuntimeError(f"The message type '{types[0]}' is invalid") from None


def echo(args):
    fields = None
    if args.field is not None:
        fields = [part for part in args.field.split(".") if part]
        if not fields:
            return f"Invalid field value '{args.field}'"
    truncate = None if args.full_length else args.truncate_length
    with cli_node(args) as node:
        name = topic_name(node, args.topic_name)
        if args.message_type is not None:
            try:
                cls = message_class(args.message_type)
            except ValueError:
                return "The passed message type is invalid"
        else:
            cls = _topic_class(node, name, args, "echo")
        # the publishers' QoS decides ours: give those not seen yet a moment
        discover(node, args, lambda: node.count_publishers(name) > 0)
        printed = []

        def show(msg) -> None:
            part = msg
            for field in fields or ():
                try:
                    part = getattr(part, field)
                except AttributeError as err:
                    raise RuntimeError(f"Invalid field '{'.'.join(fields)}': {err}") from None
            if is_message(part):
                print(message_to_yaml(part, truncate, args.no_arr, args.no_str,
                                      args.flow_style), end="---\n")
            else:
                print(part, end="\n---\n")
            printed.append(True)

        node.create_subscription(cls, name, show, echo_qos(node, name, args))
        _spin_until(node, lambda: args.once and printed, args.timeout)


# --- hz -----------------------------------------------------------------------------------
def add_hz_arguments(parser) -> None:
    parser.add_argument("topic_name", help="Name of the ROS topic to listen to (e.g. "
                        "'/fuel/levels')")
    parser.add_argument("-w", "--window", dest="window_size", type=positive_int,
                        default=DEFAULT_WINDOW_SIZE, metavar="WINDOW",
                        help="window size, in # of messages, for calculating rate "
                        f"(default: {DEFAULT_WINDOW_SIZE})")
    parser.add_argument("--wall-time", action="store_true",
                        help="calculates rate using wall time (always, here: arrivals are "
                        "timed on the steady clock)")
    add_discovery_arguments(parser)


def hz(args):
    with cli_node(args) as node:
        name = topic_name(node, args.topic_name)
        if not find_topic(node, name, _lookup_timeout(args)):
            print(f"WARNING: topic [{name}] does not appear to be published yet")
            while not find_topic(node, name):  # ros2topic waits for it as long as it takes
                pass
        rates = TopicHz(args.window_size)
        node.create_subscription(_topic_class(node, name, args, "hz"), name,
                                 lambda _: rates.add(time.monotonic_ns()),
                                 qos_profile_sensor_data, raw=True)

        def report() -> bool:
            stats = rates.report()
            if stats is not None:
                print(stats.text())
            return False

        _spin_until(node, report)


# --- info ---------------------------------------------------------------------------------
def add_info_arguments(parser) -> None:
    parser.add_argument("topic_name", help="Name of the ROS topic to get info (e.g. "
                        "'/fuel/levels')")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="Prints detailed information like the node name, node namespace, "
                        "topic type, topic type hash, GUID, and QoS Profile of the publishers "
                        "and subscribers to this topic")
    add_discovery_arguments(parser)


def info(args):
    with cli_node(args) as node:
        name = topic_name(node, args.topic_name)
        types = find_topic(node, name, _lookup_timeout(args))
        if not types:
            return f"Unknown topic '{args.topic_name}'"
        discover(node, args)  # the endpoints not seen yet
        end = "\n\n" if args.verbose else "\n"
        print(f"Type: {types[0] if len(types) == 1 else types}", end=end)
        print(f"Publisher count: {node.count_publishers(name)}", end=end)
        if args.verbose:
            for endpoint in node.get_publishers_info_by_topic(name):
                print(endpoint, end=end)
        print(f"Subscription count: {node.count_subscribers(name)}", end=end)
        if args.verbose:
            for endpoint in node.get_subscriptions_info_by_topic(name):
                print(endpoint, end=end)


# --- pub ----------------------------------------------------------------------------------
def add_pub_arguments(parser) -> None:
    parser.add_argument("topic_name", help="Name of the ROS topic to publish to (e.g. "
                        "'/fuel/valve_cmd')")
    parser.add_argument("message_type", help="Type of the ROS message (e.g. "
                        "'sensor_msgs/msg/JointState')")
    parser.add_argument("values", nargs="?", default="{}",
                        help="Values to fill the message with in YAML format (e.g. "
                        "'{name: [V1], position: [1.0]}'), otherwise the message will be "
                        "published with default values")
    parser.add_argument("-r", "--rate", metavar="N", type=positive_float, default=1.0,
                        help="Publishing rate in Hz (default: 1)")
    parser.add_argument("-p", "--print", metavar="N", type=int, default=1,
                        help="Only print every N-th published message (default: 1)")
    times = parser.add_mutually_exclusive_group()
    times.add_argument("-1", "--once", action="store_true", help="Publish one message and exit")
    times.add_argument("-t", "--times", type=nonnegative_int, default=0,
                       help="Publish this number of times and then exit")
    parser.add_argument("-w", "--wait-matching-subscriptions", type=nonnegative_int,
                        help="Wait until finding the specified number of matching "
                        "subscriptions. Defaults to 1 when using -1/--once/--times, "
                        "otherwise 0.")
    parser.add_argument("--max-wait-time-secs", type=positive_float,
                        help="The maximum wait time in seconds for "
                        "--wait-matching-subscriptions (default: no limit)")
    parser.add_argument("--keep-alive", metavar="N", type=positive_float, default=0.1,
                        help="Keep publishing node alive for N seconds after the last msg "
                        "(default: 0.1)")
    parser.add_argument("-n", "--node-name", help="Name of the created publishing node")
    add_qos_arguments(parser, "publish", "default")
    add_discovery_arguments(parser)


def refusing_readers(node, name: str, qos) -> list[str]:
    """One line per subscription of ``name`` that will not take what a publisher with
    ``qos`` sends: a reliable reader refuses a best-effort writer, a transient-local one
    a volatile writer (as our nodes' readers of the closed topics do)."""
    lines = []
    for reader in node.get_subscriptions_info_by_topic(name):
        why = []
        if (reader.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE
                and qos.reliability == QoSReliabilityPolicy.BEST_EFFORT):
            why.append("it requests reliable delivery and this publisher is best effort "
                       "(--qos-reliability reliable)")
        if (reader.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL
                and qos.durability == QoSDurabilityPolicy.VOLATILE):
            why.append("it reads transient local and this publisher is volatile "
                       "(--qos-durability transient_local)")
        if why:
            who = ("a node not named in the graph yet" if reader.node_name.startswith("_NODE_")
                   else reader.node_namespace.rstrip("/") + "/" + reader.node_name)
            lines.append(f"WARNING: the subscription of {who} on {name} will not take these "
                         f"messages: {'; '.join(why)}")
    return lines


def pub(args):
    try:
        cls = message_class(args.message_type)
    except ValueError:
        return "The passed message type is invalid"
    try:
        values = yaml.safe_load(args.values)
    except yaml.YAMLError as err:
        return f"The passed value is not valid YAML: {err}"
    if not isinstance(values, dict):
        return "The passed value needs to be a dictionary in YAML format"
    msg = cls()
    try:
        stampers = set_message_fields(msg, values)
    except ValueError as err:
        return f"Failed to populate field: {err}"
    times = 1 if args.once else args.times
    wanted = (args.wait_matching_subscriptions if args.wait_matching_subscriptions is not None
              else int(times != 0))
    if wanted == 0 and args.max_wait_time_secs is not None:
        return ("--max-wait-time-secs option is only effective with "
                "--wait-matching-subscriptions, --once or --times")
    qos = qos_from_arguments(args)
    with cli_node(args, args.node_name) as node:
        name = topic_name(node, args.topic_name)
        publisher = node.create_publisher(cls, name, qos)
        discover(node, args, lambda: node.count_subscribers(name) > 0)
        refusing = refusing_readers(node, name, qos)
        if refusing and wanted:  # every reader found and named before a match is given up
            discover(node, args)
            refusing = refusing_readers(node, name, qos)
        for line in refusing:
            print(line, file=sys.stderr)
        readers = node.count_subscribers(name)
        if refusing and readers - len(refusing) < wanted:
            # ros2topic waits on, a line a second, for a match these readers never make
            return (f"Not publishing: waiting for {wanted} matching subscription(s) would "
                    f"never end, as {len(refusing)} of the {readers} subscription(s) of "
                    f"{name} will not take these messages (above): publish with the QoS "
                    "they ask for, or with -w 0 to publish anyway")
        started = time.monotonic()
        while publisher.get_subscription_count() < wanted:
            if args.max_wait_time_secs is not None and \
                    time.monotonic() - started >= args.max_wait_time_secs:
                return (f"Timed out waiting for subscribers: Expected {wanted} subscribers "
                        f"but only got {publisher.get_subscription_count()} subscribers")
            print(f"Waiting for at least {wanted} matching subscription(s)...")
            wait_for(lambda: publisher.get_subscription_count() >= wanted, 1.0, 0.05)
        print("publisher: beginning loop")
        count = [0]

        def publish() -> None:
            now = node.get_clock().now().nanoseconds
            for stamp in stampers:
                stamp(now)
            count[0] += 1
            if args.print and count[0] % args.print == 0:
                print(f"publishing #{count[0]}: {msg!r}\n")
            publisher.publish(msg)

        publish()
        if times != 1:
            timer = node.create_timer(1.0 / args.rate, publish)
            _spin_until(node, lambda: times and count[0] >= times)
            node.destroy_timer(timer)
        # what was sent reaches its readers before we go (ros2topic only sleeps)
        publisher.wait_for_all_acked(Duration(seconds=max(1.0, args.keep_alive)))
        time.sleep(args.keep_alive)


VERBS = {
    "echo": Verb("Output messages from a topic", add_echo_arguments, echo),
    "hz": Verb("Print the average publishing rate to screen", add_hz_arguments, hz),
    "info": Verb("Print information about a topic", add_info_arguments, info),
    "list": Verb("Output a list of available topics", add_list_arguments, list_topics),
    "pub": Verb("Publish a message to a topic", add_pub_arguments, pub),
}
