"""A soak: thousands of trials through one persistent graph (plant, fault injector,
controller, recorder), with the resident memory of every node sampled as it goes, and
the bag checked afterwards: every trial there once, none lost, none twice.

    source ros2_ws/setup.bash && python bench/soak.py [--trials 2000] [--controller mpc]

The last line of output is one JSON object with the figures.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter

from c130_bringup.bag_reader import Bag, recorded_trials
from c130_bringup.domains import claimed_domain_id
from c130_bringup.experiment import Condition
from c130_bringup.graph import Graph


def rss_kib(pid: int) -> int:
    with open(f"/proc/{pid}/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS:"))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=2000)
    parser.add_argument("--controller", default="mpc")
    parser.add_argument("--every", type=int, default=250, help="memory sample interval")
    args = parser.parse_args(argv)
    samples, results = [], []
    with tempfile.TemporaryDirectory() as directory, claimed_domain_id() as domain_id:
        condition = Condition(0, args.controller, trials=args.trials)
        started = time.perf_counter()
        with Graph(condition, directory, domain_id, seed=0, faults=list(range(7)),
                   fault_draw="random") as graph:
            for trial in range(args.trials):
                results.append(graph.run_trial())
                if trial + 1 == min(100, args.trials) or (trial + 1) % args.every == 0:
                    samples.append({"trials": trial + 1, **{
                        role: rss_kib(node.proc.pid) for role, node in graph.nodes.items()}})
                    print(f"{trial + 1} trials: " + ", ".join(
                        f"{role} {kib / 1024:.1f} MiB" for role, kib in samples[-1].items()
                        if role != "trials"), flush=True)
        wall = time.perf_counter() - started
        ended = Counter({trial.number: trial.ended_count for trial in
                         recorded_trials(Bag(f"{directory}/bag")) if trial.ended_count})
    first, last = samples[0], samples[-1]
    span = (last["trials"] - first["trials"]) / 1000 or 1
    growth = {role: (last[role] - first[role]) / span for role in first if role != "trials"}
    figures = {
        "trials": args.trials, "wall_s": wall, "trials_per_s": args.trials / wall,
        "failed": sum(r.outcome != "completed" for r in results),
        "missed_deadlines": sum(r.missed_deadlines for r in results),
        "in_bag": len(ended), "lost": args.trials - len(ended),
        "duplicated": sum(1 for n in ended.values() if n > 1),
        "rss_kib": samples, "rss_growth_kib_per_1000_trials": growth}
    print(f"{args.trials} trials in {wall:.0f} s; in the bag: {len(ended)} trials, "
          f"{figures['lost']} lost, {figures['duplicated']} duplicated; failed "
          f"{figures['failed']}; RSS growth per 1000 trials after the first 100 (KiB): "
          + ", ".join(f"{role} {kib:+.0f}" for role, kib in growth.items()))
    print(json.dumps(figures, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
