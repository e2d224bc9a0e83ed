"""The pure parts of our ros2 verbs, without a graph: messages as YAML and from YAML, the
hz arithmetic, the bag-info text, the parameter texts and when discovery has settled."""
from __future__ import annotations

import time

import pytest
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterType, ParameterValue
from sensor_msgs.msg import JointState

from c130_bringup.bags.writer import BagWriter
from c130_bringup.cli import bag as bag_cli
from c130_bringup.cli.discovery import settle
from c130_bringup.cli.messages import message_class, message_to_yaml, set_message_fields
from c130_bringup.cli.param import describe_text, value_text
from c130_bringup.cli.rates import TopicHz
from c130_fuel_sim import contract, parameters, protocol
from c130_fuel_sim.node_parameters import descriptor

JOINT_STATE_YAML = """\
header:
  stamp:
    sec: 3
    nanosec: 500000000
  frame_id: trial 0
name:
- T1
- T2
position:
- 1000.0
- 0.25
velocity: []
effort: []
"""


def test_a_joint_state_prints_as_ros2_topic_echo_prints_it():
    msg = contract.channels_msg(Time(sec=3, nanosec=500_000_000), ["T1", "T2"], [1000, 0.25],
                                "trial 0")
    assert message_to_yaml(msg) == JOINT_STATE_YAML


def test_a_byte_prints_as_its_character_and_nested_lists_as_blocks():
    msg = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.ERROR, name="trial",
                                                   values=[KeyValue(key="k", value="")])])
    assert yaml.safe_load(message_to_yaml(msg))["status"] == [
        {"level": "\x02", "name": "trial", "message": "", "hardware_id": "",
         "values": [{"key": "k", "value": ""}]}]
    assert '- level: "\\x02"\n' in message_to_yaml(msg)


def test_long_arrays_and_strings_are_cut_and_can_be_left_out():
    msg = JointState(name=["x" * 5], position=[float(i) for i in range(7)])
    cut = yaml.safe_load(message_to_yaml(msg, truncate_length=3))
    assert cut["position"] == [0.0, 1.0, 2.0, "..."] and cut["name"] == ["xxx..."]
    assert yaml.safe_load(message_to_yaml(msg))["position"] == [float(i) for i in range(7)]
    left_out = yaml.safe_load(message_to_yaml(msg, no_arr=True, no_str=True))
    assert left_out["position"] == "<sequence<double>, length: 7>"
    assert left_out["header"]["frame_id"] == "<string length: 0>"
    assert message_to_yaml(msg, flow_style=True).startswith("{header: {stamp: {sec: 0")


def test_fields_are_set_from_yaml_with_whole_numbers_as_doubles():
    msg = JointState()
    set_message_fields(msg, yaml.safe_load(
        "{header: {frame_id: cli}, name: [V1, V2], position: [1, 0.5]}"))
    assert (msg.header.frame_id, list(msg.name), list(msg.position)) == \
        ("cli", ["V1", "V2"], [1.0, 0.5])
    status = DiagnosticStatus()
    set_message_fields(status, {"level": 1, "values": [{"key": "fault", "value": "2"}]})
    assert status.level == DiagnosticStatus.WARN and status.values == [KeyValue(key="fault",
                                                                                value="2")]


def test_now_and_auto_stamp_at_publication():
    msg = JointState()
    stampers = set_message_fields(msg, {"header": "auto"})
    assert abs(msg.header.stamp.sec - time.time()) < 60
    for stamp in stampers:
        stamp(7_000_000_001)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (7, 1)
    status = DiagnosticArray()
    (stamp,) = set_message_fields(status, {"header": {"stamp": "now"}})
    stamp(5)
    assert status.header.stamp.nanosec == 5


@pytest.mark.parametrize("values, words", [
    ({"nme": ["a"]}, "no field 'nme'"),
    ({"header": {"stamp": {"secs": 1}}}, "no field 'header.stamp.secs'"),
    ({"position": ["a"]}, "field 'position'"),
    (["a"], "needs to be a dictionary"),
])
def test_a_field_that_cannot_be_set_is_named(values, words):
    with pytest.raises(ValueError, match=words.replace(".", r"\.")):
        set_message_fields(JointState(), values)


def test_message_classes_are_found_by_either_type_name():
    assert message_class("sensor_msgs/msg/JointState") is JointState
    assert message_class("sensor_msgs/JointState") is JointState
    for bad in ("sensor_msgs/msg/Nope", "no_pkg/msg/X", "JointState", "sensor_msgs/srv/X"):
        with pytest.raises(ValueError, match="is invalid"):
            message_class(bad)


def arrivals(hz: TopicHz, start_ns: int, period_ns: int, count: int) -> list:
    reports = []
    for k in range(count):
        hz.add(start_ns + k * period_ns)
        reports.append(hz.report())
    return reports


def test_hz_reports_the_rate_once_a_second_of_arrivals():
    hz = TopicHz()
    reports = arrivals(hz, 10**9, 50_000_000, 61)  # 20 Hz for 3 s
    due = [(k, r) for k, r in enumerate(reports) if r is not None]
    # the first a second after the second arrival, then one a second
    assert [k for k, _ in due] == [21, 41]
    stats = due[-1][1]
    assert stats.rate == pytest.approx(20.0) and stats.window == 41
    assert (stats.min_s, stats.max_s, stats.std_s) == pytest.approx((0.05, 0.05, 0.0))
    assert stats.text() == ("average rate: 20.000\n\tmin: 0.050s max: 0.050s std dev: "
                            "0.00000s window: 41")


def test_hz_keeps_its_window_and_starts_again_when_the_clock_goes_back():
    hz = TopicHz(window=4)
    arrivals(hz, 0, 100_000_000, 3)
    arrivals(hz, 300_000_000, 200_000_000, 10)
    stats = hz.stats()
    assert stats.window == 4 and stats.rate == pytest.approx(5.0)
    hz.add(0)
    assert hz.stats() is None and hz.report() is None
    hz.add(250_000_000)
    assert hz.stats().rate == pytest.approx(4.0) and hz.stats().std_s == 0.0


def test_sizes_are_rounded_as_rosbag2_rounds_them():
    assert [bag_cli.format_size(n) for n in (0, 1023, 1024, 1536, 3 * 1024**2, 5 * 1024**5)] \
        == ["0 B", "1023 B", "1.0 KiB", "1.5 KiB", "3.0 MiB", "5120.0 TiB"]


@pytest.fixture
def utc(monkeypatch):
    monkeypatch.setenv("TZ", "UTC")
    time.tzset()
    yield
    monkeypatch.undo()
    time.tzset()


def info_of(counts: dict, start_ns: int = 1_500_000_000, duration_ns: int = 2_000_000_005):
    return {
        "version": 9, "storage_identifier": "mcap", "ros_distro": "jazzy",
        "duration": {"nanoseconds": duration_ns},
        "starting_time": {"nanoseconds_since_epoch": start_ns},
        "message_count": sum(counts.values()), "relative_file_paths": ["bag_0.mcap"],
        "topics_with_message_count": [
            {"topic_metadata": {"name": name, "type": type_name,
                                "serialization_format": "cdr"}, "message_count": count}
            for (name, type_name), count in counts.items()]}


def test_bag_info_is_rosbag2s_text(utc):
    info = info_of({("/fuel/levels", "sensor_msgs/msg/JointState"): 31,
                    ("/clock", "rosgraph_msgs/msg/Clock"): 30})
    assert bag_cli.format_bag_info(info, 39_526) == (
        "\n"
        "Files:             bag_0.mcap\n"
        "Bag size:          38.6 KiB\n"
        "Storage id:        mcap\n"
        "ROS Distro:        jazzy\n"
        "Duration:          2.000000005s\n"
        "Start:             Jan  1 1970 00:00:01.500000000 (1.500000000)\n"
        "End:               Jan  1 1970 00:00:03.500000005 (3.500000005)\n"
        "Messages:          61\n"
        "Topic information: Topic: /fuel/levels | Type: sensor_msgs/msg/JointState | Count: 31"
        " | Serialization Format: cdr\n"
        "                   Topic: /clock | Type: rosgraph_msgs/msg/Clock | Count: 30 | "
        "Serialization Format: cdr\n"
        "Service:           0\n"
        "Service information: ")


def test_service_events_are_listed_apart_and_not_counted_as_messages(utc):
    info = info_of({("/fuel/levels", "sensor_msgs/msg/JointState"): 5,
                    ("/plant/reset/_service_event", "std_srvs/srv/Trigger_Event"): 4})
    text = bag_cli.format_bag_info(info, 10)
    assert "Messages:          5\n" in text and "Topic: /plant/reset" not in text
    assert text.endswith("Service:           1\nService information: Service: /plant/reset | "
                         "Type: std_srvs/srv/Trigger | Event Count: 4 | Serialization Format: "
                         "cdr\n")


def test_a_bags_info_is_read_from_its_directory_or_its_finished_file(tmp_path):
    writer = BagWriter(tmp_path / "bag")
    writer.add_channel(protocol.CLOCK, "rosgraph_msgs/msg/Clock", [])
    for k in range(3):
        writer.write(protocol.CLOCK, b"\x00\x01\x00\x00" + bytes(8), log_time_ns=10**9 + k)
    writer.finish()
    info, size = bag_cli.read_bag_info(tmp_path / "bag")
    assert (info["message_count"], info["duration"]["nanoseconds"]) == (3, 2)
    assert size == sum(p.stat().st_size for p in (tmp_path / "bag").iterdir())
    from_file, file_size = bag_cli.read_bag_info(tmp_path / "bag" / writer.file_name)
    assert from_file == info and file_size == (tmp_path / "bag" / writer.file_name).stat().st_size
    with pytest.raises(RuntimeError, match="Could not find metadata in bag directory"):
        bag_cli.read_bag_info(tmp_path)


@pytest.mark.parametrize("value, text", [
    (ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.05),
     "Double value is: 0.05"),
    (ParameterValue(type=ParameterType.PARAMETER_INTEGER_ARRAY, integer_array_value=[0, 6]),
     "Integer values are: [0, 6]"),
    (ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="lockstep"),
     "String value is: lockstep"),
    (ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=True),
     "Boolean value is: True"),
])
def test_parameter_values_print_as_ros2_param_get_prints_them(value, text):
    assert value_text(value) == text
    assert value_text(value, hide_type=True) == text.split(": ", 1)[1]


def test_a_value_not_set_is_an_error():
    with pytest.raises(ValueError, match="Parameter not set"):
        value_text(ParameterValue())


def test_describe_shows_the_tables_meaning_range_and_allowed_values():
    sigma = next(p for p in parameters.PLANT if p.name == "noise_sigma")
    described = descriptor(sigma)
    described.name, described.type = sigma.name, ParameterType.PARAMETER_DOUBLE
    assert describe_text(described) == (
        "Parameter name: noise_sigma\n"
        "  Type: double\n"
        f"  Description: {sigma.description}\n"
        "  Constraints:\n"
        "    Min value: 0.0\n"
        "    Max value: 1.0\n"
        "    Additional constraints: a number in [0.0, 1.0]")


class FakeGraph:
    """What the QoS choices read of the graph: the endpoints of one topic."""

    def __init__(self, publishers=(), subscriptions=()):
        self.publishers, self.subscriptions = publishers, subscriptions

    def get_publishers_info_by_topic(self, _):
        return self.publishers

    def get_subscriptions_info_by_topic(self, _):
        return self.subscriptions


def endpoint(qos, node_name="plant"):
    from types import SimpleNamespace
    return SimpleNamespace(qos_profile=qos, node_name=node_name, node_namespace="/")


def echo_args(**flags):
    from argparse import Namespace
    return Namespace(**{"qos_profile": "sensor_data", "qos_depth": None, "qos_history": None,
                        "qos_reliability": None, "qos_durability": None, **flags})


def test_echo_asks_for_what_every_publisher_offers(capsys):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from c130_bringup.cli.topic import echo_qos

    ours = echo_qos(FakeGraph([endpoint(contract.STREAM_QOS)] * 2), "/t", echo_args())
    assert (ours.reliability, ours.durability, ours.depth) == \
        (ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 5)
    assert capsys.readouterr().out == ""
    mixed = echo_qos(FakeGraph([endpoint(contract.STREAM_QOS), endpoint(contract.OPEN_QOS)]),
                     "/t", echo_args())
    assert (mixed.reliability, mixed.durability) == \
        (ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE)
    assert capsys.readouterr().out == (
        "Some, but not all, publishers are offering QoSDurabilityPolicy.TRANSIENT_LOCAL. "
        "Falling back to QoSDurabilityPolicy.VOLATILE as it will connect to all publishers\n")
    told = echo_qos(FakeGraph([endpoint(contract.STREAM_QOS)]), "/t",
                    echo_args(qos_reliability="best_effort"))
    assert (told.reliability, told.durability) == \
        (ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE)


def test_pub_names_the_readers_that_refuse_its_qos():
    from c130_bringup.cli.topic import refusing_readers

    graph = FakeGraph(subscriptions=[endpoint(contract.NEWEST_QOS),
                                     endpoint(contract.OPEN_QOS, "recorder")])
    (line,) = refusing_readers(graph, "/fuel/leak", contract.OPEN_QOS)
    assert line == ("WARNING: the subscription of /plant on /fuel/leak will not take these "
                    "messages: it reads transient local and this publisher is volatile "
                    "(--qos-durability transient_local)")
    assert refusing_readers(graph, "/fuel/leak", contract.NEWEST_QOS) == []


def timed_views(changes):
    """A view of the graph that changes ``changes`` seconds after its first look."""
    start = []

    def look():
        now = time.monotonic()
        if not start:
            start.append(now)
        return sum(now - start[0] >= t for t in changes)
    return look


def test_discovery_has_settled_once_nothing_new_came_for_the_quiet_time():
    started = time.monotonic()
    assert settle(timed_views([0.1, 0.2]), quiet=0.3, timeout=5.0, poll=0.01)
    assert 0.5 <= time.monotonic() - started < 2.0   # the last change at 0.2, then 0.3 quiet


def test_discovery_that_never_settles_ends_at_the_timeout():
    started = time.monotonic()
    assert not settle(timed_views([0.05 * k for k in range(1, 100)]), quiet=0.3,
                      timeout=0.6, poll=0.01)
    assert 0.6 <= time.monotonic() - started < 2.0


def test_discovery_ends_at_once_when_what_was_looked_for_is_found():
    started = time.monotonic()
    assert settle(timed_views([]), quiet=10.0, timeout=10.0, done=lambda: True)
    assert time.monotonic() - started < 1.0
