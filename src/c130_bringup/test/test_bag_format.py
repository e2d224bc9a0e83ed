"""The ros2 MCAP profile's schema text and metadata, against golden text and rosbags."""
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory
from rosbags.typesys import Stores, get_typestore

from c130_bringup.bags import rosbag2
from c130_fuel_sim import contract, protocol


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
    name = protocol.TOPIC_TYPES[topic]
    assert name == contract.TOPICS[topic][0].__module__.split(".")[0] + "/msg/" + \
        contract.TOPICS[topic][0].__name__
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


def test_the_offered_qos_of_a_bag_written_without_dds_is_what_dds_reports():
    """The contract's profile as DDS reports it for our publishers (with liveliness
    resolved from the system default to automatic)."""
    for topic, (_, profile) in contract.TOPICS.items():
        (offered,) = rosbag2.qos_dicts([profile])
        assert rosbag2.writer_qos(topic) == [{**offered, "liveliness": "automatic"}]
