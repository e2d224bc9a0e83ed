"""Closed-loop steps per second through the DDS graph (plant + MPC + recorder, lockstep)
against a bare rclpy ping-pong between two processes, measured in turns in one run,
with what a condition costs besides its steps (graph start-up, trial restart p50/p99,
shutdown, a condition change in a running graph); with --paper, the whole paper.yaml campaign with --jobs 2 through DDS (its
wall time and campaign_efficiency: its lockstep steps per second over one graph's) and
in-process (its wall time against the CPU time of its processes divided by 2, and against
the plant's and controllers' own compute divided by 2).

    source ros2_ws/setup.bash && python bench/closed_loop.py [--trials 40] [--paper]

The last line of output is one JSON object with the figures.
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from sensor_msgs.msg import JointState

from c130_bringup.experiment.conditions import Condition
from c130_bringup.graph.domains import claimed_domain_id
from c130_bringup.graph.graph import Graph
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


class PingPong:
    """One JointState each way between this process and a pong process, like a lockstep
    step, both sides spun by rclpy's own executor (ours spin batched: this is the bare
    middleware). Kept up between measurements, so they can alternate with the loop's."""

    def __init__(self, domain_id: int):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.echo = subprocess.Popen([sys.executable, __file__, "--pong", str(domain_id)])
        self.context = Context()
        rclpy.init(args=[], context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("bench_ping", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.count = self.rounds = 0
        self.publisher = self.node.create_publisher(JointState, PING, contract.STREAM_QOS)
        self.subscription = self.node.create_subscription(JointState, PONG, self._on_pong,
                                                          contract.NEWEST_QOS)
        deadline = time.monotonic() + 20.0
        while not (self.subscription.get_publisher_count() > 0
                   and self.publisher.get_subscription_count() > 0):
            assert time.monotonic() < deadline, "the pong process did not match"
            self.executor.spin_once(timeout_sec=0.01)

    def _send(self, k: int) -> None:
        self.publisher.publish(contract.levels_msg(contract.sim_time(k, 1.0), [50.0] * 6))

    def _on_pong(self, msg) -> None:
        self.count += 1
        if self.count < self.rounds:
            self._send(self.count)

    def round_trips(self, rounds: int) -> tuple[int, float]:
        """``rounds`` round trips and the wall seconds they took."""
        self.count, self.rounds = 0, rounds
        started = time.perf_counter()
        self._send(0)
        deadline = time.monotonic() + 120.0
        while self.count < rounds:
            assert time.monotonic() < deadline, "the ping-pong stalled"
            self.executor.spin_once(timeout_sec=0.1)
        return rounds, time.perf_counter() - started

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()
        self.echo.terminate()
        self.echo.wait()


def closed_loop(domain_id: int, trials: int, ping: PingPong, rounds: int,
                segments: int = 4) -> dict:
    """Lockstep steps per second of plant + MPC + recorder, trials started by reset, and
    what the graph costs around them; the ping-pong's round trips in turns with the
    loop's trials (``segments`` of each), so both see the same moments of a shared,
    noisy machine (measured one after the other, their ratio varied 0.33-0.50)."""
    with tempfile.TemporaryDirectory() as directory:
        graph = Graph(Condition(0, "mpc", trials=trials), directory, domain_id, seed=0,
                      faults=list(range(7)), fault_draw="sequential")
        started = time.perf_counter()
        results, loop_s, pings, ping_s = [], 0.0, 0, 0.0
        with graph:
            up = time.perf_counter()
            for _ in range(segments):
                done, took = ping.round_trips(rounds // segments)
                pings, ping_s = pings + done, ping_s + took
                began = time.perf_counter()
                results += [graph.run_trial() for _ in range(trials // segments)]
                loop_s += time.perf_counter() - began
            ran = time.perf_counter()
        down = time.perf_counter()
    restarts = np.array([r.restart_ms for r in results])
    return {"closed_loop_steps_per_s": sum(r.steps for r in results) / loop_s,
            "ping_pong_round_trips_per_s": pings / ping_s,
            "graph_startup_s": up - started, "graph_shutdown_s": down - ran,
            "trial_restart_ms_p50": float(np.percentile(restarts, 50)),
            "trial_restart_ms_p99": float(np.percentile(restarts, 99))}


def condition_changes(domain_id: int, changes: int) -> dict:
    """Wall seconds from one condition's last trial end to the next condition's first trial
    start in one graph (``Graph.switch`` and the first restart): to another noise level of
    the same controller (parameters only), and to another controller (a new process)."""
    def condition(index: int, controller: str) -> Condition:
        return Condition(index, controller, noise=0.01 * index, trials=1)

    same, other = [], []
    with tempfile.TemporaryDirectory() as directory:
        with Graph(condition(0, "mpc"), Path(directory) / "c0", domain_id, seed=0,
                   faults=[1], fault_draw="sequential") as graph:
            graph.run_trial()
            for index in range(1, 2 * changes + 1):
                controller = "mpc" if index % 2 or index > changes else "all_open"
                kind_changes = controller != graph.condition.controller
                started = time.perf_counter()
                graph.switch(condition(index, controller), Path(directory) / f"c{index}")
                switched = time.perf_counter() - started
                result = graph.run_trial()
                (other if kind_changes else same).append(switched + result.restart_ms / 1e3)
    return {"condition_change_s_p50": float(np.median(same)),
            "condition_change_s_max": float(np.max(same)),
            "controller_change_s_p50": float(np.median(other))}


def paper_campaign(transport: str) -> dict:
    """Wall time of paper.yaml with --jobs 2, its lockstep steps, the CPU seconds the
    plant and controllers took (in-process: from the campaign's own records) and the CPU
    seconds the campaign's processes took in all (it and its workers: start-up, bags)."""
    with tempfile.TemporaryDirectory() as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        subprocess.run(["ros2", "run", "c130_bringup", "campaign", "--config",
                        str(ROOT / "src/c130_bringup/config/paper.yaml"), "--out", out,
                        "--jobs", "2", "--transport", transport], check=True,
                       stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - started
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        trials = [t for marker in Path(out).glob("*/condition.json")
                  for t in json.loads(marker.read_text())["trials"]]
    return {"wall_s": wall, "steps": sum(t["steps"] for t in trials),
            "compute_s": sum(t.get("compute_s", 0.0) for t in trials),
            "cpu_s": (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=40)
    parser.add_argument("--rounds", type=int, default=2000)
    parser.add_argument("--changes", type=int, default=10, help="condition changes timed")
    parser.add_argument("--paper", action="store_true", help="also time paper.yaml, --jobs 2")
    parser.add_argument("--pong", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.pong is not None:
        return pong(args.pong)
    # a domain each: a graph's parameter clients could otherwise meet the services of the
    # graph stopped just before on the same domain, still in DDS's discovery for a moment
    with claimed_domain_id() as domain_id, claimed_domain_id() as other_domain, \
            claimed_domain_id() as ping_domain:
        ping = PingPong(ping_domain)
        try:
            figures = closed_loop(domain_id, args.trials, ping, args.rounds)
        finally:
            ping.close()
        figures |= condition_changes(other_domain, args.changes)
    loop, bare = figures["closed_loop_steps_per_s"], figures["ping_pong_round_trips_per_s"]
    figures |= {"ratio": loop / bare, "ratio_target": 0.5}
    print(f"closed loop (plant + MPC + recorder, lockstep): {loop:.0f} steps/s")
    print(f"bare rclpy ping-pong between two processes:    {bare:.0f} round trips/s")
    print(f"ratio {loop / bare:.2f} (target >= 0.5: {'met' if loop / bare >= 0.5 else 'MISSED'})")
    print(f"graph start-up {figures['graph_startup_s']:.2f} s, shutdown "
          f"{figures['graph_shutdown_s']:.2f} s; trial restart p50 "
          f"{figures['trial_restart_ms_p50']:.1f} ms, p99 {figures['trial_restart_ms_p99']:.1f} ms "
          f"(target p50 < 10 ms: {'met' if figures['trial_restart_ms_p50'] < 10 else 'MISSED'})")
    change = figures["condition_change_s_p50"]
    print(f"condition change in a running graph (parameters, run, next bag): p50 {change:.3f} s, "
          f"max {figures['condition_change_s_max']:.3f} s (target < 0.5 s: "
          f"{'met' if change < 0.5 else 'MISSED'}); to another controller (a new process): "
          f"p50 {figures['controller_change_s_p50']:.2f} s")
    if args.paper:
        dds, inside = paper_campaign("dds"), paper_campaign("in-process")
        efficiency = dds["steps"] / dds["wall_s"] / loop
        bound = inside["wall_s"] / (inside["compute_s"] / 2)
        floor = inside["compute_s"] / 2  # the plant's and controllers' own CPU, on two cores
        figures |= {"paper_campaign_jobs2_s": dds["wall_s"], "paper_campaign_steps": dds["steps"],
                    "controllers_compute_floor_s": floor,
                    "dds_wall_over_compute_floor": dds["wall_s"] / floor,
                    "campaign_efficiency": efficiency, "campaign_efficiency_target": 1.0,
                    "paper_campaign_target_s": 60,
                    "in_process_paper_campaign_jobs2_s": inside["wall_s"],
                    "in_process_compute_s": inside["compute_s"],
                    "in_process_wall_over_compute_per_job": bound,
                    "in_process_cpu_s": inside["cpu_s"],
                    "in_process_wall_over_cpu_per_core": inside["wall_s"] / (inside["cpu_s"] / 2),
                    "in_process_wall_over_cpu_per_core_target": 1.25}
        print(f"paper.yaml through DDS, --jobs 2: {dds['wall_s']:.0f} s for {dds['steps']} "
              f"steps (target < 60 s: {'met' if dds['wall_s'] < 60 else 'MISSED'}); "
              f"campaign_efficiency {efficiency:.2f} (target >= 1.0: "
              f"{'met' if efficiency >= 1.0 else 'MISSED'})")
        print(f"the plant and controllers alone need {floor:.1f} s of the two cores: DDS wall / "
              f"that = {dds['wall_s'] / floor:.1f}")
        per_core = inside["wall_s"] / (inside["cpu_s"] / 2)
        print(f"paper.yaml in-process, --jobs 2: {inside['wall_s']:.1f} s, bags included; the "
              f"plant and controllers computed {inside['compute_s']:.1f} s of it (wall / (that / "
              f"2) = {bound:.2f}); its processes took {inside['cpu_s']:.1f} s of CPU in all, "
              f"start-up and bags included: wall / (CPU / 2) = {per_core:.2f} (target <= 1.25: "
              f"{'met' if per_core <= 1.25 else 'MISSED'})")
    print(json.dumps(figures, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
