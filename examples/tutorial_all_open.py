#!/usr/bin/env python3
"""A controller written the way the rclpy tutorials teach, with nothing of this project:
default QoS (``create_publisher(..., 10)``), the contract's topics and message type, and
an answer to every measurement with its stamp copied. It opens every valve, so its
trials equal the built-in ``all_open``'s.

    python3 examples/tutorial_all_open.py        # beside a running plant and fault injector
    # or as a campaign condition:
    #   - {command: "python3 examples/tutorial_all_open.py", label: tutorial_all_open}
"""
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import JointState

VALVES = ["V1", "V2", "VLA", "VRA", "V3", "V4"]


class TutorialAllOpen(Node):
    def __init__(self):
        super().__init__("tutorial_all_open")
        self.publisher = self.create_publisher(JointState, "/fuel/valve_cmd", 10)
        self.subscription = self.create_subscription(JointState, "/fuel/levels",
                                                     self.on_levels, 10)

    def on_levels(self, msg):
        command = JointState()
        command.header.stamp = msg.header.stamp      # which step this answers
        command.header.frame_id = self.get_name()
        command.name = VALVES
        command.position = [1.0] * len(VALVES)
        self.publisher.publish(command)


def main():
    rclpy.init()
    node = TutorialAllOpen()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
