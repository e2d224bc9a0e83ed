"""Chaos: a campaign run twice through the DDS graph, undisturbed and while a bounded
killer SIGKILLs a node of its graph every few trials (each kind of node once, in a random
order, a few milliseconds into a trial); then both are evaluated and their trials.csv
compared, trial for trial, on every column a rerun cannot change (timings can).

    source ros2_ws/setup.bash && python bench/chaos.py [--out DIR] [--trials 8] [--every 2]
        [--seed 1] [--config FILE] [--at-start]

``--at-start`` also kills one node (a kind drawn with the seed) 0.3 s after its first
process appeared, while the graph is still starting (the graph heals it before its first
trial).

The killer ends only processes of its own campaign (their command lines name its output
directory). The last line of output is one JSON object with the figures.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import random
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from c130_bringup.experiment.config import load_campaign
from c130_bringup.graph import processes
from c130_bringup.graph.trial_client import RosSession
from c130_fuel_sim import contract, metrics, protocol

#: Every column of trials.csv a rerun of a lockstep trial cannot change.
DETERMINISTIC = ("condition", "trial", "seed", "fault", "diagnosed", "steps", "max_imbalance",
                 "total_imbalance", "stranded_fuel", "missed_deadlines",
                 "evaluations_per_step", "outcome", "excluded", *metrics.DIAGNOSIS_METRICS)
#: Each kind of node by its executable (``lib/<package>/<executable>``); any other
#: executable of c130_ftc_controllers is a controller.
KINDS = {"recorder": "c130_bringup/recorder", "plant": "c130_fuel_sim/plant",
         "fault_injector": "c130_fuel_sim/fault_injector",
         "estimator": "c130_ftc_controllers/estimator",
         "diagnoser": "c130_ftc_controllers/diagnoser",
         "prognoser": "c130_ftc_controllers/prognoser"}
CONFIG = """\
# Every kind of node in the graph: MPC (horizon 2) on the estimator's estimates, told the
# fault by the diagnoser, its trials predicted by the prognoser.
trials: {trials}
seed: 5
faults: [1, 2, 3, 4, 5, 6]
fault_draw: sequential
conditions:
  - {{controller: mpc, horizon: 2, estimator: kalman, diagnosis: diagnoser,
      prognoser: ours}}
  - {{controller: mpc, horizon: 2, estimator: kalman, diagnosis: diagnoser, noise: 0.02,
      prognoser: ours}}
"""


def kind_of(argv: list[str]) -> str | None:
    for kind, executable in KINDS.items():
        if any(arg.endswith("lib/" + executable) for arg in argv):
            return kind
    if any("lib/c130_ftc_controllers/" in arg for arg in argv):
        return "controller"
    return None


def nodes_of(out: Path) -> dict[str, int]:
    """The live node processes of the campaign writing into ``out``, by kind (the newest
    of each kind)."""
    found = {}
    for proc in sorted(Path("/proc").iterdir(), key=lambda p: int(p.name) if p.name.isdigit()
                       else -1):
        try:
            argv = (proc / "cmdline").read_bytes().decode().split("\0")
        except (OSError, ValueError):
            continue
        if "--ros-args" in argv and any(str(out) in arg for arg in argv):
            kind = kind_of(argv)
            if kind is not None:
                found[kind] = int(proc.name)
    return found


def domain_of(pid: int) -> int:
    environ = Path(f"/proc/{pid}/environ").read_bytes().decode().split("\0")
    return int(next(v.split("=", 1)[1] for v in environ if v.startswith("ROS_DOMAIN_ID=")))


class Starts(Node):
    """Counts the trials the plant starts (each start once, by its stamp)."""

    def __init__(self, **kwargs):
        super().__init__("chaos_starts", **kwargs)
        self.starts: list[tuple[str, int]] = []
        self.seen: set[int] = set()
        self.create_subscription(DiagnosticArray, protocol.TRIAL_EVENTS, self._on_event,
                                 contract.STREAM_QOS)

    def _on_event(self, msg):
        values = protocol.find_status(msg, protocol.TRIAL_STATUS)
        stamp = protocol.stamp_ns(msg.header.stamp)
        if values and values[""] == protocol.TRIAL_STARTED and stamp not in self.seen:
            self.seen.add(stamp)
            self.starts.append((values.get("run", ""), int(values["trial"])))


class Killer(threading.Thread):
    """Every ``every`` trial starts, a few milliseconds into the trial, SIGKILL one node of
    the campaign's graph: each kind once, in a random order (``seed``); never in the last
    trial of a condition, so no kill lands between conditions."""

    def __init__(self, out: Path, trials: int, every: int, seed: int, at_start: bool = False):
        super().__init__(daemon=True)
        self.out, self.trials, self.every, self.at_start = out, trials, every, at_start
        self.rng = random.Random(seed)
        self.kills: list[dict] = []
        self.done = threading.Event()

    def _kill_while_starting(self) -> None:
        """One node, 0.3 s after its first process appeared (the graph is not up yet)."""
        kind = self.rng.choice(sorted(set(KINDS) - {"estimator", "diagnoser", "prognoser"}
                              | {"controller"}))
        while not self.done.is_set() and kind not in nodes_of(self.out):
            time.sleep(0.01)
        time.sleep(0.3)
        pid = nodes_of(self.out).get(kind)
        if pid is not None:
            os.kill(pid, signal.SIGKILL)
            self.kills.append({"kind": kind, "pid": pid, "run": "", "trial": -1})
            print(f"killed the {kind} ({pid}) while the graph started", flush=True)

    def run(self) -> None:
        if self.at_start:
            self._kill_while_starting()
        while not self.done.is_set() and not nodes_of(self.out).get("plant"):
            time.sleep(0.05)
        if self.done.is_set():
            return
        session = RosSession(domain_of(nodes_of(self.out)["plant"]))
        try:
            starts = session.add(Starts)
            while not starts.starts and not self.done.is_set():  # every node is up
                time.sleep(0.01)
            kinds = sorted(nodes_of(self.out))
            self.rng.shuffle(kinds)
            due = self.every
            while kinds and not self.done.is_set():
                time.sleep(0.002)
                if len(starts.starts) < due:
                    continue
                run, trial = starts.starts[-1]
                due = len(starts.starts) + self.every
                if trial >= self.trials - 1:
                    continue
                time.sleep(self.rng.uniform(0.005, 0.03))
                kind = kinds.pop()
                pid = nodes_of(self.out).get(kind)
                if pid is not None:
                    os.kill(pid, signal.SIGKILL)
                    self.kills.append({"kind": kind, "pid": pid, "run": run, "trial": trial})
                    print(f"killed the {kind} ({pid}) in trial {trial} of {run}", flush=True)
        finally:
            session.close()


def campaign(config: Path, out: Path) -> tuple[int, float]:
    started = time.perf_counter()
    result = processes.run(["ros2", "run", "c130_bringup", "campaign", "--config", str(config),
                            "--out", str(out)], 1800)
    if result.returncode:
        print(result.stderr, file=sys.stderr)
    evaluated = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)], 600)
    return result.returncode or evaluated.returncode, time.perf_counter() - started


def rows(out: Path) -> list[dict]:
    with open(out / "trials.csv") as table:
        return [{k: row[k] for k in DETERMINISTIC} for row in csv.DictReader(table)]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", help="where both campaigns go (default: a temporary one)")
    parser.add_argument("--config", help="the experiment (default: two conditions with "
                        "every kind of node, --trials each)")
    parser.add_argument("--trials", type=int, default=8)
    parser.add_argument("--every", type=int, default=2, help="trials between kills")
    parser.add_argument("--seed", type=int, default=1, help="the kill order's")
    parser.add_argument("--at-start", action="store_true", help="also kill a node 0.3 s "
                        "after its first process appeared, while the graph starts")
    args = parser.parse_args(argv)
    out = Path(args.out or tempfile.mkdtemp(prefix="chaos-"))
    out.mkdir(parents=True, exist_ok=True)
    config = Path(args.config) if args.config else out / "chaos.yaml"
    if not args.config:
        config.write_text(CONFIG.format(trials=args.trials))
    trials = min(c.trials for c in load_campaign(config).conditions)
    calm_code, calm_s = campaign(config, out / "undisturbed")
    killer = Killer(out / "chaos", trials, args.every, args.seed, args.at_start)
    killer.start()
    chaos_code, chaos_s = campaign(config, out / "chaos")
    killer.done.set()
    killer.join()
    calm, chaos = rows(out / "undisturbed"), rows(out / "chaos")
    records = [json.loads(path.read_text())
               for path in sorted((out / "chaos").glob("*/condition.json"))]
    figures = {
        "kills": {kill["kind"]: sum(k["kind"] == kill["kind"] for k in killer.kills
                                    if k["trial"] >= 0) for kill in killer.kills
                  if kill["trial"] >= 0},
        "killed_at_start": [k["kind"] for k in killer.kills if k["trial"] < 0],
        "killed_in": killer.kills,
        "reruns": [r for record in records for r in record["reruns"]],
        "restarts": [record["restarts"] for record in records],
        "complete": calm_code == 0 and chaos_code == 0
        and all(record["status"] == "complete" for record in records),
        "rows": len(chaos), "equal": calm == chaos,
        "differing": [(a, b) for a, b in zip(calm, chaos) if a != b][:3],
        "undisturbed_s": calm_s, "chaos_s": chaos_s, "out": str(out)}
    print(f"{len(killer.kills)} nodes killed ({', '.join(k['kind'] for k in killer.kills)}); "
          f"{len(figures['reruns'])} trials run again; trials.csv {len(chaos)} rows, "
          f"{'equal to' if figures['equal'] else 'DIFFERENT from'} the undisturbed run's; "
          f"{calm_s:.0f} s undisturbed, {chaos_s:.0f} s under chaos")
    print(json.dumps(figures, sort_keys=True))
    return 0 if figures["equal"] and figures["complete"] else 1


if __name__ == "__main__":
    sys.exit(main())
