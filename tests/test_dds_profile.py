"""The Fast DDS profile every shell of the project loads (ros2_ws/fastdds.xml, through
setup.bash): a profile with an error is dropped by Fast DDS with a log line only, and
its defaults are back, so what the profile changes is checked where it shows."""
from __future__ import annotations

from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import JointState

from c130_bringup.graph.processes import wait_for
from c130_fuel_sim import contract, protocol


def test_a_publisher_hears_its_readers_acknowledge_within_a_second(launch, session):
    """A stopping node waits for its last samples to be acknowledged; with Fast DDS's
    default heartbeat (every 3 s) that wait ran out its whole grace on every stop."""
    launch("c130_fuel_sim", "plant")  # its command reader is the remote reader here
    node = session.add(Node, node_name="acknowledged")
    publisher = node.create_publisher(JointState, protocol.VALVE_CMD, contract.OPEN_QOS)
    assert wait_for(lambda: publisher.get_subscription_count() > 0, 20.0)
    for attempt in range(3):  # the plant refuses them (no trial), after receiving them
        publisher.publish(contract.valves_msg(contract.sim_time(attempt, 1.0), [1.0] * 6))
        assert publisher.wait_for_all_acked(Duration(seconds=1.0)), attempt
