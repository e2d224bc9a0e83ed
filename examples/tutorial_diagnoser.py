#!/usr/bin/env python3
"""A diagnoser written the way the rclpy tutorials teach, with nothing of this project: a
rule of thumb on the contract's topics. A tank that falls by more than the engines can
draw from it in a step (10, and a margin for the sensors) is leaking; it says so on
/fuel/diagnosis after every measurement, with the step it decided at, in the form the
fault injector's announcement has, so every controller of the arena can act on it.

    python3 examples/tutorial_diagnoser.py        # beside a running graph
    # or in a campaign condition:
    #   - {controller: mpc, diagnosis: diagnoser,
    #      diagnoser_command: "python3 examples/tutorial_diagnoser.py"}

Two things of the contract matter: the diagnosis is published transient local (the
controllers read it so, to learn of it when they join late: a volatile publisher would be
refused), and ``decided_step`` is the trial step of the measurement it answers (a
controller acts on step k by the word on step k - 1).
"""
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

TANKS = ["T1", "T2", "TLA", "TRA", "T3", "T4"]
LATCHED = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
MOST_A_STEP = 10.0 + 3.0   # the engines' draw from one tank, and a margin for the sensors


class TutorialDiagnoser(Node):
    def __init__(self):
        super().__init__("tutorial_diagnoser")
        self.publisher = self.create_publisher(DiagnosticArray, "/fuel/diagnosis", LATCHED)
        self.create_subscription(JointState, "/fuel/levels", self.on_levels, LATCHED)
        self.create_subscription(DiagnosticArray, "/trial/events", self.on_event, LATCHED)
        self.trial = None      # (frame, start stamp ns, dt, scenario id)
        self.previous = None
        self.leaking = None

    def on_event(self, msg):
        status = msg.status[0]
        values = {kv.key: kv.value for kv in status.values}
        if status.name != "trial" or status.message != "started":
            return
        run = values.get("run", "")
        start = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        # the plant's frame for the trial's state messages: its number, run and start stamp
        frame = f"trial {values['trial']}" + (f" of {run}" if run else "") + f" #{start}"
        if self.trial is None or start > self.trial[1]:
            self.trial = (frame, start, float(values["dt"]), int(values["scenario_id"]))
            self.previous, self.leaking = None, None
            self.announce(-1, msg.header.stamp)

    def on_levels(self, msg):
        if self.trial is None or msg.header.frame_id != self.trial[0]:
            return
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        step = round((stamp - self.trial[1]) / (self.trial[2] * 1e9))
        levels = dict(zip(msg.name, msg.position))
        if self.previous is not None and self.leaking is None:
            falls = {tank: self.previous[tank] - levels[tank] for tank in TANKS}
            worst = max(falls, key=falls.get)
            if falls[worst] > MOST_A_STEP:
                self.leaking = worst
        self.previous = levels
        self.announce(step, msg.header.stamp)

    def announce(self, step, stamp):
        scenario = f"leak {self.leaking}" if self.leaking else "none"
        values = {"scenario": scenario, "scenario_id": self.trial[3], "decided_step": step}
        msg = DiagnosticArray()
        msg.header.stamp = stamp
        msg.status = [DiagnosticStatus(name="diagnosis", message=f"diagnosed {scenario}",
                                       values=[KeyValue(key=k, value=str(v))
                                               for k, v in values.items()])]
        self.publisher.publish(msg)


def main():
    rclpy.init()
    node = TutorialDiagnoser()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
