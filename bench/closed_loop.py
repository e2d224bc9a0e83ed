"""Closed-loop steps per second through the DDS graph (plant + MPC + recorder, lockstep)
against a bare rclpy ping-pong between two processes, measured side by side in one run;
and, with --paper, the wall time of the whole paper.yaml campaign with --jobs 2.

    source ros2_ws/setup.bash && python bench/closed_loop.py [--trials 40] [--paper]

The last line of output is one JSON object with the figures.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sensor_msgs.msg import JointState

from c130_bringup.domains import claimed_domain_id
from c130_bringup.experiment import Condition
from c130_bringup.graph import Graph
from c130_bringup.processes import wait_for
from c130_bringup.trial_client import ros_session
from c130_fuel_sim import contract

ROOT = Path(__file__).resolve().parents[1]
PING, PONG = "/bench/ping", "/bench/pong"


def pong(domain_id: int) -> None:
    """The echo side: a process of its own, as the plant is."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    rclpy.init(domain_id=domain_id)
    node = rclpy.create_node("bench_pong")
    publisher = node.create_publisher(JointState, PONG, contract.STREAM_QOS)
    node.create_subscription(JointState, PING, publisher.publish, contract.NEWEST_QOS)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


def ping_pong(domain_id: int, rounds: int) -> float:
    """Round trips per second of one JointState each way, like a lockstep step."""
    echo = subprocess.Popen([sys.executable, __file__, "--pong", str(domain_id)])
    try:
        with ros_session(domain_id) as session:
            from rclpy.node import Node

            class Pinger(Node):
                def __init__(self, **kwargs):
                    super().__init__("bench_ping", **kwargs)
                    self.count = 0
                    self.pub = self.create_publisher(JointState, PING, contract.STREAM_QOS)
                    self.sub = self.create_subscription(JointState, PONG, self.on_pong,
                                                        contract.NEWEST_QOS)

                def on_pong(self, msg):
                    self.count += 1
                    if self.count < rounds:
                        self.send(self.count)

                def send(self, k):
                    self.pub.publish(contract.levels_msg(contract.sim_time(k, 1.0), [50.0] * 6))

            pinger = session.add(Pinger)
            assert wait_for(lambda: pinger.sub.get_publisher_count() > 0
                            and pinger.pub.get_subscription_count() > 0, 20.0)
            started = time.perf_counter()
            pinger.send(0)
            assert wait_for(lambda: pinger.count >= rounds, 120.0, interval=0.001)
            return rounds / (time.perf_counter() - started)
    finally:
        echo.terminate()
        echo.wait()


def closed_loop(domain_id: int, trials: int) -> float:
    """Lockstep steps per second of plant + MPC + recorder, trials started by reset."""
    with tempfile.TemporaryDirectory() as directory, \
            Graph(Condition(0, "mpc", trials=trials), directory, domain_id, seed=0,
                  faults=list(range(7)), fault_draw="sequential") as graph:
        steps, started = 0, time.perf_counter()
        for _ in range(trials):
            steps += graph.run_trial().steps
        return steps / (time.perf_counter() - started)


def paper_campaign() -> float:
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        subprocess.run(["ros2", "run", "c130_bringup", "campaign", "--config",
                        str(ROOT / "src/c130_bringup/config/paper.yaml"), "--out", out,
                        "--jobs", "2"], check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - started


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=40)
    parser.add_argument("--rounds", type=int, default=2000)
    parser.add_argument("--paper", action="store_true", help="also time paper.yaml, --jobs 2")
    parser.add_argument("--pong", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.pong is not None:
        return pong(args.pong)
    with claimed_domain_id() as domain_id:
        loop = closed_loop(domain_id, args.trials)
        bare = ping_pong(domain_id, args.rounds)
    figures = {"closed_loop_steps_per_s": loop, "ping_pong_round_trips_per_s": bare,
               "ratio": loop / bare, "ratio_target": 0.5}
    print(f"closed loop (plant + MPC + recorder, lockstep): {loop:.0f} steps/s")
    print(f"bare rclpy ping-pong between two processes:    {bare:.0f} round trips/s")
    print(f"ratio {loop / bare:.2f} (target >= 0.5: {'met' if loop / bare >= 0.5 else 'MISSED'})")
    if args.paper:
        wall = paper_campaign()
        figures |= {"paper_campaign_jobs2_s": wall, "paper_campaign_target_s": 300}
        print(f"paper.yaml, --jobs 2: {wall:.0f} s (target < 300 s: "
              f"{'met' if wall < 300 else 'MISSED'})")
    print(json.dumps(figures, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
