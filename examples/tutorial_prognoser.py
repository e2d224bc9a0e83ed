#!/usr/bin/env python3
"""A prognoser written the way the rclpy tutorials teach, with nothing of this project: it
extrapolates the fall of the total fuel. At every measurement it says on /fuel/prognosis
when the trial will end (the fuel down to 5, what the pumps cannot draw) if the fuel goes
on falling as it fell over the last step, and the fuel stranded then (5); it gives no
spread and no threshold crossing (NaN), which the contract allows.

    python3 examples/tutorial_prognoser.py        # beside a running graph
    # or in a campaign condition:
    #   - {controller: mpc, prognoser_command: "python3 examples/tutorial_prognoser.py"}

Three things of the contract matter: a prognosis is stamped like the measurement it
predicts from and carries its frame (the trial it belongs to), its times are seconds from
the trial's start, and it is published transient local (the recorder reads it so). The
trial's start is read from the measurement's own frame (``trial 3 of RUN #START_NS``):
topics arrive in no fixed order, so a trial's first measurement can come before its
start event on /trial/events, and a prognoser that waited for the event would miss it.
"""
import math

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

LATCHED = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
EMPTY = 5.0   # the fuel the trial ends at, when every pump works
CHANNELS = ["end_time", "end_time_std", "stranded_fuel", "stranded_fuel_std",
            "threshold_time", "threshold_time_std", "decision_ms"]


def nanoseconds(stamp):
    return stamp.sec * 10**9 + stamp.nanosec


class TutorialPrognoser(Node):
    def __init__(self):
        super().__init__("tutorial_prognoser")
        self.publisher = self.create_publisher(JointState, "/fuel/prognosis", LATCHED)
        self.create_subscription(JointState, "/fuel/levels", self.on_levels, LATCHED)
        self.start = None      # the current trial's start stamp (ns)
        self.previous = None   # (time, total fuel) of the last measurement

    def on_levels(self, msg):
        _, sep, start = msg.header.frame_id.rpartition(" #")
        if not (sep and start.isdigit()):
            return  # not a trial's measurement
        if int(start) != self.start:  # a new trial (or one run again)
            self.start, self.previous = int(start), None
        now = (nanoseconds(msg.header.stamp) - self.start) / 1e9
        total = sum(msg.position)
        end = math.nan
        if self.previous is not None and self.previous[1] > total:
            rate = (self.previous[1] - total) / (now - self.previous[0])
            end = now + max(total - EMPTY, 0.0) / rate
        self.previous = (now, total)
        out = JointState()
        out.header = msg.header   # its stamp and its trial's frame
        out.name = CHANNELS
        out.position = [end, math.nan, EMPTY, math.nan, math.nan, math.nan, math.nan]
        self.publisher.publish(out)


def main():
    rclpy.init()
    node = TutorialPrognoser()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
