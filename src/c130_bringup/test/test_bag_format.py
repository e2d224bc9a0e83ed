"""The ros2 MCAP profile's schema text and metadata, against golden text and rosbags."""
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory
from rosbags.typesys import Stores, get_typestore

from c130_bringup.bags import rosbag2
from c130_fuel_sim import contract


def msg_file(package, name):
    return (Path(get_package_share_directory(package)) / "msg" / f"{name}.msg").read_text()


def test_joint_state_definition_is_the_concatenated_msg_text():
    separator = "=" * 80 + "\n"
    golden = (msg_file("sensor_msgs", "JointState")
              + "\n" + separator + "MSG: std_msgs/Header\n" + msg_file("std_msgs", "Header")
              + "\n" + separator + "MSG: builtin_interfaces/Time\n"
              + msg_file("builtin_interfaces", "Time"))
    assert rosbag2.message_definition("sensor_msgs/msg/JointState") == golden


@pytest.mark.parametrize("topic", sorted(contract.TOPICS))
def test_every_contract_type_has_the_dependencies_rosbags_finds(topic):
    from c130_bringup.bags.recorder_node import type_name
    name = type_name(contract.TOPICS[topic][0])
    ours = rosbag2.message_definition(name)
    theirs, _ = get_typestore(Stores.ROS2_JAZZY).generate_msgdef(name, ros_version=2)
    headers = [line for line in ours.splitlines() if line.startswith("MSG: ")]
    assert sorted(headers) == sorted(line for line in theirs.splitlines()
                                     if line.startswith("MSG: "))


def test_qos_is_recorded_as_rosbag2_writes_it():
    (qos,) = rosbag2.qos_dicts([contract.STREAM_QOS])
    assert (qos["history"], qos["depth"], qos["reliability"], qos["durability"]) == \
        ("keep_last", 1000, "reliable", "transient_local")
    # rosbag2's "infinite" duration: the largest int64 of nanoseconds, split as it writes it
    assert qos["deadline"] == {"sec": 9_223_372_036, "nsec": 854_775_807} == \
        {"sec": (2**63 - 1) // 10**9, "nsec": (2**63 - 1) % 10**9}


def test_the_in_process_messages_are_the_nodes_messages():
    """The in-process transport builds plain dicts; encoded, they decode to what the
    nodes' builders (``contract``) publish, field for field."""
    from mcap.records import Schema
    from mcap_ros2._dynamic import serialize_dynamic
    from mcap_ros2.decoder import DecoderFactory
    from rclpy.serialization import serialize_message

    from c130_bringup.campaign import in_process as ours

    def decoded(type_name, data):
        schema = Schema(id=1, name=type_name, encoding="ros2msg",
                        data=rosbag2.message_definition(type_name).encode())
        return DecoderFactory().decoder_for("cdr", schema)(data)

    def same(type_name, node_message, plain):
        encode = serialize_dynamic(type_name, rosbag2.message_definition(type_name))
        ours_encoded = plain if isinstance(plain, bytes) else encode[type_name](plain)
        # field for field (each decoder makes classes of its own, so compare their text)
        assert repr(decoded(type_name, ours_encoded)) == \
            repr(decoded(type_name, serialize_message(node_message)))

    stamp_ns = 3_500_000_000
    same(contract.JOINT_STATE,
         contract.levels_msg(contract.sim_time(7, 0.5), [1, 2, 3, 4, 5, 6.5], "trial 2"),
         ours.joint_state(stamp_ns, contract.fuel_system.TANKS, [1, 2, 3, 4, 5, 6.5], "trial 2"))
    # JointState is encoded by hand: byte for byte the generic encoder's, whatever the
    # lengths that move its alignment padding
    encode = serialize_dynamic(contract.JOINT_STATE,
                               rosbag2.message_definition(contract.JOINT_STATE))
    for frame, names, values in (("", [], []), ("t", ["a"], [1.5]), ("trial 12 of run_7", [
            "V1", "V2x", "VLA3"], [0.0, -1e300, 3.25]), ("ab", ["imbalance"], [2.0])):
        ns = 1_234_567_891_011
        assert ours.joint_state(ns, names, values, frame) == encode[contract.JOINT_STATE]({
            "header": {"stamp": {"sec": 1234, "nanosec": 567_891_011}, "frame_id": frame},
            "name": names, "position": values, "velocity": [], "effort": []})
    same("diagnostic_msgs/msg/DiagnosticArray",
         contract.status_array(contract.sim_time(7, 0.5), "trial", "started",
                               {"trial": 3, "dt": 0.5}),
         ours.status_array(stamp_ns, "trial", "started", {"trial": 3, "dt": 0.5}))
    # the offered QoS is the contract's profile as DDS reports it for our publishers (with
    # liveliness resolved from the system default to automatic)
    for topic, (_, profile) in contract.TOPICS.items():
        (offered,) = rosbag2.qos_dicts([profile])
        assert rosbag2.writer_qos(topic) == [{**offered, "liveliness": "automatic"}]
