"""Our ros2's topic, node, param and bag verbs against real nodes started by ``ros2 run``,
each test on a domain of its own: what a user types first to look at the graph."""
from __future__ import annotations

import re
import signal
import subprocess
import time

import numpy as np
import pytest
import yaml
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from c130_bringup.bags import rosbag2
from c130_bringup.bags.reader import Bag
from c130_bringup.bags.writer import BagWriter
from c130_bringup.graph import processes
from c130_bringup.graph.processes import wait_for
from c130_fuel_sim import contract, model, parameters, protocol
from graph_helpers import Collector

#: A realtime plant at RATE simulated seconds a wall second, with a step of DT: 20 steps a
#: wall second, a trial ~60 s of wall time (1,200 steps), long enough to measure its rate;
#: its stamps (0.025 s apart) come 20 times a second, so a rate read from them, not from
#: the arrivals, is off by half.
RATE = 0.5
DT = 0.025
#: The contract's topics in the graph these tests start: every one but the estimator's and
#: the prognoser's.
LOOP_TOPICS = {topic: kind for topic, kind in protocol.TOPIC_TYPES.items()
               if topic not in (protocol.ESTIMATED_LEVELS, protocol.PROGNOSIS)}
#: Generous for discovery on a loaded machine: the verb's own participant joins the graph.
SPIN = "2"


class Probe(Node):
    """Looks at the graph from the test, publishing and subscribing nothing."""

    def __init__(self, **kwargs):
        super().__init__("test_probe", **kwargs)


@pytest.fixture
def ros2(domain_id):
    """``ros2(*args)`` runs our ros2 on the test's domain; ``ros2.together(args, ...)``
    runs several at once (each waits out its discovery: side by side they wait once)."""
    env = {"ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}

    def together(*commands, timeout: float = 60.0) -> list[subprocess.CompletedProcess]:
        started = [processes.start(["ros2", *args], env, stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True) for args in commands]
        try:
            outputs = [proc.communicate(timeout=timeout) for proc in started]
            return [subprocess.CompletedProcess(proc.args, proc.returncode, *output)
                    for proc, output in zip(started, outputs)]
        finally:
            for proc in started:
                processes.stop(proc)

    def run(*args, timeout: float = 60.0) -> subprocess.CompletedProcess:
        (result,) = together(args, timeout=timeout)
        return result

    run.together = together
    run.env = env
    return run


def start_realtime_loop(launch, session):
    """Plant (realtime), fault injector and all_open controller, once the test sees every
    topic of the contract in the graph but the estimator's and the prognoser's (neither
    runs)."""
    launch("c130_fuel_sim", "plant", {"mode": "realtime", "rate": RATE, "dt": DT})
    launch("c130_fuel_sim", "fault_injector", {"fault": 0})
    launch("c130_ftc_controllers", "all_open", {"dt": DT})
    probe = session.add(Probe)

    def missing():
        return set(LOOP_TOPICS) - dict(probe.get_topic_names_and_types()).keys()
    assert wait_for(lambda: not missing() and probe.count_publishers(protocol.VALVE_CMD) > 0,
                    30.0), f"not in the graph: {sorted(missing())}"
    return probe


def start_plant(launch, session):
    launch("c130_fuel_sim", "plant")
    probe = session.add(Probe)
    assert wait_for(lambda: "plant" in probe.get_node_names(), 20.0)
    return probe


def endpoints(info_text: str) -> list[dict[str, str]]:
    """The endpoint blocks of ``topic info --verbose`` as dicts ('Node name': 'plant', ...)."""
    blocks = []
    for block in info_text.split("\n\n"):
        if "Node name:" in block:
            blocks.append(dict(line.strip().split(": ", 1) for line in block.splitlines()
                               if ": " in line))
    return blocks


def test_help_lists_the_commands_and_verbs_provided(ros2):
    top = ros2("--help")
    assert top.returncode == 0
    for command in ("bag", "node", "param", "run", "topic"):
        assert re.search(rf"^  {command} +\S", top.stdout, re.M), top.stdout
    topic = ros2("topic", "--help")
    assert topic.returncode == 0
    assert [v for v in ("echo", "hz", "info", "list", "pub") if f"    {v} " in topic.stdout] \
        == ["echo", "hz", "info", "list", "pub"], topic.stdout


def test_topic_list_shows_the_contracts_topics_with_their_types(launch, session, ros2):
    start_realtime_loop(launch, session)
    result, plain = ros2.together(("topic", "list", "-t", "--spin-time", SPIN),
                                  ("topic", "list", "--spin-time", SPIN))
    assert result.returncode == 0, result.stderr
    listed = dict(re.fullmatch(r"(\S+) \[(\S+)\]", line).groups()
                  for line in result.stdout.splitlines())
    assert {topic: listed.get(topic) for topic in LOOP_TOPICS} == LOOP_TOPICS
    assert set(LOOP_TOPICS) <= set(plain.stdout.splitlines())


def test_echo_once_prints_one_joint_state_with_the_six_channels(launch, session, ros2):
    start_realtime_loop(launch, session)
    result = ros2("topic", "echo", "--once", protocol.LEVELS)
    assert result.returncode == 0, result.stderr
    assert result.stdout.endswith("---\n")
    (document,) = [d for d in yaml.safe_load_all(result.stdout) if d is not None]
    assert list(document) == ["header", "name", "position", "velocity", "effort"]
    assert document["name"] == list(model.TANKS)
    full = model.initial_levels().max()
    assert len(document["position"]) == 6 and all(0 <= v <= full for v in document["position"])
    assert re.fullmatch(r"trial \d+ #\d+", document["header"]["frame_id"])


def test_echo_field_prints_the_field_alone(launch, session, ros2):
    start_realtime_loop(launch, session)
    result = ros2("topic", "echo", "--once", protocol.LEVELS, "--field", "header.stamp")
    assert result.returncode == 0, result.stderr
    (document,) = [d for d in yaml.safe_load_all(result.stdout) if d is not None]
    assert list(document) == ["sec", "nanosec"]


class Arrivals(Node):
    """When each message of ``topic`` arrives here (monotonic ns), read as hz reads it."""

    def __init__(self, topic: str, **kwargs):
        super().__init__("test_arrivals", **kwargs)
        self.times: list[int] = []
        self.sub = self.create_subscription(JointState, topic,
                                            lambda _: self.times.append(time.monotonic_ns()),
                                            qos_profile_sensor_data)


def test_hz_reports_the_rate_the_messages_arrive_at(launch, session):
    """hz times arrivals by the wall clock, which a loaded machine slows (the realtime
    plant's timer falls behind its rate): its report is held against this test's own
    timing of the same arrivals, over as many intervals as it says it averaged, not
    against the plant's nominal rate."""
    start_realtime_loop(launch, session)
    arrivals = session.add(Arrivals, topic=protocol.LEVELS)
    assert wait_for(lambda: arrivals.times, 30.0)  # ours is there before hz's
    hz = launch.command(["ros2", "topic", "hz", protocol.LEVELS])
    reports = lambda: re.findall(  # noqa: E731
        r"average rate: ([\d.]+)\n\tmin: ([\d.]+)s max: ([\d.]+)s std dev: [\d.]+s "
        r"window: (\d+)\n", hz.output())
    assert wait_for(lambda: len(reports()) >= 3, 30.0), hz.output()
    seen_ns = time.monotonic_ns()
    rate, min_s, max_s, window = (float(x) for x in reports()[-1])
    ours = [t for t in arrivals.times if t <= seen_ns][-int(window) - 1:]
    assert len(ours) == window + 1, (window, len(ours))
    assert rate == pytest.approx(window * 1e9 / (ours[-1] - ours[0]), rel=0.1), hz.output()
    # its shortest and longest intervals hold the middle one this test saw (10% for the
    # two processes' own jitter)
    middle = float(np.median(np.diff(ours))) / 1e9
    assert 0.9 * min_s <= middle <= 1.1 * max_s, (hz.output(), middle)


def test_info_verbose_shows_each_endpoints_node_and_qos(launch, session, ros2):
    start_realtime_loop(launch, session)
    result, commands, counts = ros2.together(
        ("topic", "info", protocol.LEVELS, "--verbose", "--spin-time", SPIN),
        ("topic", "info", protocol.VALVE_CMD, "-v", "--spin-time", SPIN),
        ("topic", "info", protocol.VALVE_CMD, "--spin-time", SPIN))
    assert result.returncode == 0, result.stderr
    (plant,) = [e for e in endpoints(result.stdout) if e["Endpoint type"] == "PUBLISHER"]
    assert (plant["Node name"], plant["Topic type"], plant["Reliability"],
            plant["Durability"]) == ("plant", protocol.JOINT_STATE, "RELIABLE",
                                     "TRANSIENT_LOCAL")
    assert result.stdout.startswith(f"Type: {protocol.JOINT_STATE}\n\nPublisher count: 1\n\n")
    # the plant's reader of the open command topic asks for no more than volatile
    by_type = {e["Endpoint type"]: e for e in endpoints(commands.stdout)}
    assert (by_type["PUBLISHER"]["Node name"], by_type["SUBSCRIPTION"]["Node name"],
            by_type["SUBSCRIPTION"]["Durability"]) == ("all_open", "plant", "VOLATILE")
    assert counts.stdout == (f"Type: {protocol.JOINT_STATE}\nPublisher count: 1\n"
                             "Subscription count: 1\n")


def test_pub_once_delivers_the_message_it_was_given(launch, session, ros2):
    collector = session.add(Collector, topics=(protocol.VALVE_CMD,))
    result = ros2("topic", "pub", "--once", protocol.VALVE_CMD, protocol.JOINT_STATE,
                  "{header: {frame_id: cli}, name: [V1, V2, VLA, VRA, V3, V4], "
                  "position: [1, 0, 1, 0, 1, 0]}")
    assert result.returncode == 0, result.stderr
    assert "publisher: beginning loop" in result.stdout
    assert wait_for(lambda: collector.messages[protocol.VALVE_CMD], 10.0)
    (msg,) = collector.messages[protocol.VALVE_CMD]
    assert (msg.header.frame_id, list(msg.name), list(msg.position)) == \
        ("cli", list(model.VALVES), [1.0, 0.0, 1.0, 0.0, 1.0, 0.0])


def test_pub_once_stops_with_the_warning_when_no_subscription_can_take_it(launch, session,
                                                                         ros2):
    start_plant(launch, session)  # it reads /fuel/leak transient local
    result = ros2("topic", "pub", "--once", protocol.LEAK,
                  "diagnostic_msgs/msg/DiagnosticArray", "{}", timeout=30)  # ros2topic: forever
    assert result.returncode == 1
    assert (f"WARNING: the subscription of /plant on {protocol.LEAK} will not take these "
            "messages: it reads transient local and this publisher is volatile "
            "(--qos-durability transient_local)\n") in result.stderr
    assert result.stderr.endswith(
        "Not publishing: waiting for 1 matching subscription(s) would never end, as 1 of the "
        f"1 subscription(s) of {protocol.LEAK} will not take these messages (above): publish "
        "with the QoS they ask for, or with -w 0 to publish anyway\n")
    assert "Waiting for at least" not in result.stdout


def test_node_list_and_info_show_the_nodes_and_their_endpoints(launch, session, ros2):
    start_plant(launch, session)
    listed, info = ros2.together(("node", "list", "--spin-time", SPIN),
                                 ("node", "info", "/plant", "--spin-time", SPIN))
    assert listed.returncode == 0 and "/plant" in listed.stdout.splitlines()
    assert "_ros2cli" not in listed.stdout and "/test_probe" in listed.stdout.splitlines()
    assert info.returncode == 0, info.stderr
    sections = re.split(r"^  (\w[\w ]*):$", info.stdout, flags=re.M)
    found = dict(zip(sections[1::2], sections[2::2]))
    assert f"    {protocol.LEVELS}: {protocol.JOINT_STATE}" in found["Publishers"]
    assert f"    {protocol.VALVE_CMD}: {protocol.JOINT_STATE}" in found["Subscribers"]
    assert "    /plant/reset: std_srvs/srv/Trigger" in found["Service Servers"]
    assert info.stdout.startswith("/plant\n")


def test_node_list_shows_every_node_with_its_default_spin(launch, session, ros2):
    """Each list a participant of its own, as a user's runs are: a fixed half second of
    discovery (ros2cli's without its daemon) missed nodes in 2 of 8 such lists here."""
    start_realtime_loop(launch, session)
    for _ in range(4):
        listed = ros2("node", "list")
        assert listed.returncode == 0, listed.stderr
        assert listed.stdout.splitlines() == ["/all_open", "/fault_injector", "/plant",
                                              "/test_probe"]


def read_then_close(env, argv, lines: int) -> tuple[int, str]:
    """``ros2 argv | head -n lines``: its exit code and stderr once the reader has gone."""
    proc = processes.start(["ros2", *argv], env, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(lines):
            assert proc.stdout.readline(), proc.stderr.read()
        proc.stdout.close()
        return proc.wait(timeout=60), proc.stderr.read()
    finally:
        processes.stop(proc)


def test_echo_and_param_list_end_quietly_when_their_reader_goes(launch, session, ros2):
    start_realtime_loop(launch, session)
    # echo prints a message every step; param list a node at a time, after each one's call
    for argv in (("topic", "echo", protocol.LEVELS), ("param", "list")):
        code, stderr = read_then_close(ros2.env, argv, 1)
        assert (code, stderr) == (signal.SIGPIPE, ""), argv


def test_bag_record_names_the_projects_recorder(ros2):
    result = ros2("bag", "record", "-a")
    assert result.returncode == 2
    assert "ros2 run c130_bringup recorder --ros-args -p bag:=DIR" in result.stderr


def test_param_get_and_set_round_trip_and_a_bad_value_gets_the_nodes_reason(
        launch, session, ros2):
    start_plant(launch, session)
    assert ros2("param", "get", "/plant", "noise_sigma").stdout == "Double value is: 0.0\n"
    result = ros2("param", "set", "/plant", "noise_sigma", "0.05")
    assert (result.returncode, result.stdout) == (0, "Set parameter successful\n")
    assert ros2("param", "get", "/plant", "noise_sigma").stdout == "Double value is: 0.05\n"

    mode = next(p for p in parameters.PLANT if p.name == "mode")
    with pytest.raises(parameters.ParameterError) as reason:
        mode.check("fast")
    refused = ros2("param", "set", "/plant", "mode", "fast")
    assert (refused.returncode, refused.stderr) == (1, f"Setting parameter failed: "
                                                       f"{reason.value}\n")
    assert ros2("param", "get", "/plant", "mode", "--hide-type").stdout == "lockstep\n"


def test_param_describe_and_list_show_the_nodes_table(launch, session, ros2):
    start_plant(launch, session)
    result = ros2("param", "describe", "/plant", "noise_sigma", "seed")
    assert result.returncode == 0, result.stderr
    sigma = next(p for p in parameters.PLANT if p.name == "noise_sigma")
    assert (f"Parameter name: noise_sigma\n  Type: double\n  Description: {sigma.description}"
            "\n  Constraints:\n    Min value: 0.0\n    Max value: 1.0\n") in result.stdout
    assert "Parameter name: seed\n  Type: integer\n" in result.stdout
    assert "    Min value: 0\n    Max value: 2147483647\n    Step: 1\n" in result.stdout
    listed = ros2("param", "list", "/plant")
    names = [line.strip() for line in listed.stdout.splitlines()]
    assert {p.name for p in parameters.PLANT} <= set(names) and names == sorted(names)


def test_unknown_topics_nodes_and_parameters_are_errors_in_ros2clis_words(ros2):
    topic, node, param, echo = ros2.together(
        ("topic", "info", "/no_such_topic"), ("node", "info", "/no_such_node"),
        ("param", "get", "/no_such_node", "x", "--timeout", "1"),
        ("topic", "echo", "/no_such_topic"))
    assert (topic.returncode, topic.stderr) == (1, "Unknown topic '/no_such_topic'\n")
    assert (node.returncode, node.stderr) == (1, "Unable to find node '/no_such_node'\n")
    assert (param.returncode, param.stderr) == (1, "Node not found\n")
    assert echo.returncode == 1
    assert echo.stderr == "Could not determine the type for the passed topic\n"


def write_bag(directory, levels: int, clocks: int) -> None:
    """A bag our writer made, as a recording would: true levels and clocks."""
    writer = BagWriter(directory)
    writer.add_channel(protocol.TRUE_LEVELS, protocol.JOINT_STATE,
                       rosbag2.writer_qos(protocol.TRUE_LEVELS))
    writer.add_channel(protocol.CLOCK, "rosgraph_msgs/msg/Clock",
                       rosbag2.writer_qos(protocol.CLOCK))
    for k in range(max(levels, clocks)):
        stamp = contract.sim_time(k, 1.0)
        if k < levels:
            writer.write(protocol.TRUE_LEVELS, serialize_message(
                contract.levels_msg(stamp, np.full(6, 100.0 - k), "trial 0")),
                log_time_ns=10**18 + k * 10**6)
        if k < clocks:
            writer.write(protocol.CLOCK, serialize_message(Clock(clock=stamp)),
                         log_time_ns=10**18 + k * 10**6 + 1)
    writer.finish()


def test_bag_info_gives_the_counts_of_its_metadata(ros2, tmp_path):
    bag = tmp_path / "bag"
    write_bag(bag, levels=7, clocks=4)
    result = ros2("bag", "info", str(bag))
    assert result.returncode == 0, result.stderr
    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    shown = dict(re.findall(r"Topic: (\S+) \| Type: \S+ \| Count: (\d+) \|", result.stdout))
    assert shown == {t["topic_metadata"]["name"]: str(t["message_count"])
                     for t in metadata["topics_with_message_count"]} \
        == {protocol.TRUE_LEVELS: "7", protocol.CLOCK: "4"}
    assert f"\nMessages:          {metadata['message_count']}\n" in result.stdout
    assert "\nStorage id:        mcap\n" in result.stdout
    assert f"\nFiles:             {bag.name}_0.mcap\n" in result.stdout
    names = ros2("bag", "info", "-t", str(bag))
    assert names.stdout.splitlines() == [protocol.TRUE_LEVELS, protocol.CLOCK]
    missing = ros2("bag", "info", str(tmp_path / "nothing"))
    assert missing.returncode == 2 and "Bag path" in missing.stderr


def test_bag_play_publishes_what_replay_publishes(launch, session, tmp_path):
    bag = tmp_path / "bag"
    write_bag(bag, levels=6, clocks=6)
    listener = session.add(Collector, topics=(protocol.TRUE_LEVELS,), durable=True)
    heard = listener.messages[protocol.TRUE_LEVELS]
    flags = [str(bag), "--rate", "0", "--wait-for-subscribers", "20",
             "--topics", protocol.TRUE_LEVELS]
    runs = []
    for argv in (["ros2", "bag", "play", *flags], ["ros2", "run", "c130_bringup", "replay",
                                                  *flags]):
        before = len(heard)
        player = launch.command(argv)
        assert wait_for(lambda p=player: p.poll() is not None, 60.0) and player.poll() == 0, \
            player.output()
        assert wait_for(lambda n=before: len(heard) >= n + 6, 10.0)
        runs.append([(protocol.stamp_ns(m.header.stamp), list(m.name), list(m.position))
                     for m in heard[before:]])
        assert "replay: 6 messages on 1 topics" in player.output()
    recorded = [(protocol.stamp_ns(m.message.header.stamp), list(m.message.name),
                 list(m.message.position)) for m in Bag(bag).messages([protocol.TRUE_LEVELS])]
    assert runs[0] == runs[1] == recorded
