"""What the live view costs the closed loop: lockstep steps per second of plant + MPC +
recorder (trials restarted by reset, through ``Graph``) without the live node, with it and
no client, with it and a stalled client (subscribed to every topic, never reading), and
with it and a client that reads everything, measured in turns in one graph's life (the
live node is started and stopped between segments), with the live node's CPU per step and
its memory (RSS) while the stalled client hangs on.

    source ros2_ws/setup.bash && python bench/live_view.py [--trials 40] [--rounds 4]

Target: with a stalled client, steps/s within 5% of the run without the live node. The
last line of output is one JSON object with the figures.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from c130_bringup.experiment.conditions import Condition
from c130_bringup.graph.domains import claimed_domain_id
from c130_bringup.graph.graph import Graph
from c130_bringup.graph.processes import NodeProcess, ros_args, wait_for
from c130_bringup.live.client import LiveClient, StalledClient
from c130_fuel_sim import protocol

TICKS = os.sysconf("SC_CLK_TCK")
KINDS = ("without", "idle", "stalled", "reading")
#: Untimed trials every segment starts with: one of each fault, so, with a live node, the
#: best-achievable searches (once per fault, in a child process at nice 19, when a client
#: watches them) are done before the live node's CPU per step is counted.
WARM_TRIALS = 7
#: Seconds of quiet before a segment is timed, after the untimed trials (and the live
#: node's start or stop, whose discovery traffic every node of the graph handles).
QUIET = 1.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


class Reader:
    """A client that reads (and decodes) everything as fast as it can, in a process of its
    own (in this one it would take the GIL from the trial client)."""

    def __init__(self, port: int):
        self.proc = subprocess.Popen([sys.executable, __file__, "--read", str(port)],
                                     stdout=subprocess.PIPE, text=True)
        self.count = 0

    @staticmethod
    def run(port: int) -> None:
        client, count = LiveClient(f"ws://127.0.0.1:{port}"), 0
        client.subscribe(sorted(client.channels))
        signal.signal(signal.SIGTERM, lambda *_: (print(count, flush=True), os._exit(0)))
        while True:
            if client.receive(0.1) is not None:
                count += 1

    def close(self) -> None:
        self.proc.terminate()
        self.count = int(self.proc.communicate(timeout=10)[0].strip() or 0)


def live_node(graph: Graph, directory: Path, port: int, http_port: int) -> NodeProcess:
    node = NodeProcess("c130_bringup", "live", ros_args({"port": port, "http_port": http_port}),
                       graph.env, str(directory / f"live-{time.monotonic_ns()}.log")).start()
    assert wait_for(lambda: _listening(port) or node.poll() is not None, 30.0), node.output()
    assert node.poll() is None, node.output()
    assert reads(graph, protocol.TRIAL_EVENTS), "the live node does not read the trial events"
    return node


def reads(graph: Graph, topic: str, timeout: float = 30.0) -> bool:
    """Whether the live node reads ``topic`` (within ``timeout``), and a moment more for
    the match (a node reads a topic only while a client watches it)."""
    found = wait_for(lambda: any(i.node_name == "live" for i in
                                 graph.client.get_subscriptions_info_by_topic(topic)), timeout)
    time.sleep(0.3)
    return found


def settle(pid: int, quiet: float = 1.0, timeout: float = 120.0) -> None:
    """Until the live node has had no child process for ``quiet`` seconds: the
    best-achievable searches (a child process each, nice 19) are done."""
    deadline, since = time.monotonic() + timeout, time.monotonic()
    while time.monotonic() < deadline and time.monotonic() - since < quiet:
        if any(Path(task, "children").read_text().split()
               for task in Path(f"/proc/{pid}/task").iterdir()):
            since = time.monotonic()
        time.sleep(0.05)


def _listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def measure(domain_id: int, trials: int, rounds: int) -> dict:
    steps = {kind: 0 for kind in KINDS}
    wall = {kind: 0.0 for kind in KINDS}
    rates: dict[str, list[float]] = {kind: [] for kind in KINDS}  # per round
    live_cpu = {kind: 0.0 for kind in KINDS}
    graph_cpu = {kind: 0.0 for kind in KINDS}  # the plant's, the controller's, the recorder's
    rss: list[float] = []
    read = 0
    with tempfile.TemporaryDirectory() as name:
        directory = Path(name)
        with Graph(Condition(0, "mpc", trials=trials), directory, domain_id, seed=0,
                   faults=list(range(7)), fault_draw="sequential") as graph:
            graph.run_trial()  # warm: the first trial's start-up learning is not a step
            for round_ in range(rounds):
                for kind in KINDS[round_ % 4:] + KINDS[:round_ % 4]:  # each kind in each place
                    node = client = None
                    if kind != "without":
                        port = free_port()
                        node = live_node(graph, directory, port, free_port())
                        if kind == "stalled":
                            client = StalledClient("127.0.0.1", port)
                        elif kind == "reading":
                            client = Reader(port)
                        if client is not None:
                            assert reads(graph, protocol.LEVELS), "no reader for a watched topic"
                    for _ in range(WARM_TRIALS):  # one of each fault: its limit asked for
                        graph.run_trial()
                    if node is not None:
                        settle(node.proc.pid)
                        cpu_before = cpu_s(node.proc.pid)
                    time.sleep(QUIET)
                    graph_cpu_before = sum(cpu_s(n.proc.pid) for n in graph.nodes.values())
                    began, done = time.perf_counter(), 0
                    for _ in range(trials):
                        done += graph.run_trial().steps
                    took = time.perf_counter() - began
                    steps[kind] += done
                    wall[kind] += took
                    graph_cpu[kind] += sum(cpu_s(n.proc.pid) for n in graph.nodes.values()) \
                        - graph_cpu_before
                    rates[kind].append(done / took)
                    if node is not None:
                        live_cpu[kind] += cpu_s(node.proc.pid) - cpu_before
                        if kind == "stalled":
                            rss.append(rss_mib(node.proc.pid))
                        client is not None and client.close()
                        if kind == "reading":  # its count comes with its close
                            read += client.count
                        node.stop()
    figures = {f"{kind}_steps_per_s": steps[kind] / wall[kind] for kind in KINDS}
    base = figures["without_steps_per_s"]
    figures |= {f"{kind}_ratio": figures[f"{kind}_steps_per_s"] / base for kind in KINDS[1:]}
    # each round's ratio to the same round's run without: the machine's drift cancels
    figures |= {f"{kind}_ratio_median_of_rounds": float(np.median(
        np.array(rates[kind]) / np.array(rates["without"]))) for kind in KINDS[1:]}
    figures |= {f"{kind}_live_cpu_ms_per_step": 1e3 * live_cpu[kind] / steps[kind]
                for kind in KINDS[1:]}
    figures |= {f"{kind}_graph_cpu_ms_per_step": 1e3 * graph_cpu[kind] / steps[kind]
                for kind in KINDS}
    figures |= {"stalled_rss_mib": rss, "steps_per_kind": steps["without"],
                "reading_client_messages": read, "target_stalled_ratio": 0.95}
    return figures


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=40, help="trials per segment")
    parser.add_argument("--rounds", type=int, default=4, help="segments of each kind")
    parser.add_argument("--read", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.read is not None:
        return Reader.run(args.read)
    with claimed_domain_id() as domain_id:
        figures = measure(domain_id, args.trials, args.rounds)
    print(f"closed loop (plant + MPC + recorder, lockstep), {figures['steps_per_kind']} steps "
          f"of each kind, in turns:")
    print(f"  without the live node:               {figures['without_steps_per_s']:.0f} steps/s; "
          f"the graph's nodes {figures['without_graph_cpu_ms_per_step']:.3f} ms CPU per step")
    for kind, label in (("idle", "live node, no client"), ("stalled", "live node, a stalled client"),
                        ("reading", "live node, a reading client")):
        print(f"  {label + ':':36} {figures[f'{kind}_steps_per_s']:.0f} steps/s, ratio "
              f"{figures[f'{kind}_ratio']:.3f} (median of rounds "
              f"{figures[f'{kind}_ratio_median_of_rounds']:.3f}); live node "
              f"{figures[f'{kind}_live_cpu_ms_per_step']:.3f}, the graph's nodes "
              f"{figures[f'{kind}_graph_cpu_ms_per_step']:.3f} ms CPU per step")
    ratio = min(figures["stalled_ratio"], figures["stalled_ratio_median_of_rounds"])
    print(f"stalled client: ratio {ratio:.3f} (target >= 0.95: {'met' if ratio >= 0.95 else 'MISSED'})"
          f"; live node RSS at the end of each stalled segment: "
          f"{', '.join(f'{m:.1f}' for m in figures['stalled_rss_mib'])} MiB")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
