"""A soak: thousands of trials through one persistent graph (plant, fault injector,
controller, recorder), with the resident memory of every node sampled as it goes, and
the bag checked afterwards: every trial there once, none lost, none twice.

    source ros2_ws/setup.bash && python bench/soak.py [--trials 2000] [--controller mpc]
    python bench/soak.py --realtime --rate 20 --minutes 10

Lockstep (the default) runs ``--trials`` trials as fast as the graph steps. ``--realtime``
runs the plant on its wall-clock timer at ``--rate`` steps a second for ``--minutes``: a
step whose command had not come by the next tick is a missed deadline.

The last line of output is one JSON object with the figures.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time

from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.experiment.conditions import Condition
from c130_bringup.graph.domains import claimed_domain_id
from c130_bringup.graph.graph import Graph


def rss_kib(pid: int) -> int:
    with open(f"/proc/{pid}/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS:"))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=2000, help="lockstep: trials to run")
    parser.add_argument("--controller", default="mpc")
    parser.add_argument("--every", type=int, default=250,
                        help="lockstep: memory sample interval, in trials")
    parser.add_argument("--realtime", action="store_true", help="the plant on its timer")
    parser.add_argument("--rate", type=float, default=20.0, help="realtime: steps a second")
    parser.add_argument("--minutes", type=float, default=10.0,
                        help="realtime: how long the trials run, from when the graph is up")
    parser.add_argument("--every-s", type=float, default=30.0,
                        help="realtime: memory sample interval, in seconds")
    args = parser.parse_args(argv)
    samples, results = [], []
    with tempfile.TemporaryDirectory() as directory, claimed_domain_id() as domain_id:
        condition = Condition(0, args.controller, trials=args.trials,
                              rate=args.rate if args.realtime else 0.0)
        started = time.perf_counter()
        with Graph(condition, directory, domain_id, seed=0, faults=list(range(7)),
                   fault_draw="random") as graph:
            # realtime: the trials run for --minutes once the graph is up (its start-up,
            # seconds on a loaded machine, is not the soak)
            up = time.perf_counter()
            ends = up + args.minutes * 60

            def sample(label: dict) -> None:
                samples.append({**label, **{role: rss_kib(node.proc.pid)
                                            for role, node in graph.nodes.items()}})
                print(", ".join(f"{k} {v}" for k, v in label.items()) + ": " + ", ".join(
                    f"{role} {samples[-1][role] / 1024:.1f} MiB" for role in graph.nodes),
                    flush=True)
            next_sample = up + min(60.0, args.minutes * 6)  # after a warm-up
            while (time.perf_counter() < ends if args.realtime
                   else len(results) < args.trials):
                results.append(graph.run_trial())
                done, now = len(results), time.perf_counter()
                if args.realtime and (now >= next_sample or now >= ends):
                    sample({"trials": done, "minutes": round((now - started) / 60, 2)})
                    next_sample = now + args.every_s
                elif not args.realtime and (done == min(100, args.trials)
                                            or done % args.every == 0):
                    sample({"trials": done})
            graph.settle()
        wall = time.perf_counter() - started
        recorded = recorded_trials(Bag(f"{directory}/bag"))
    run = len(results)
    ended = {trial.number: trial for trial in recorded if trial.ended_count}
    first, last = samples[0], samples[-1]
    unit, per = ("minutes", 10.0) if args.realtime else ("trials", 1000.0)
    span = (last[unit] - first[unit]) / per or 1
    roles = [k for k in first if k not in ("trials", "minutes")]
    growth = {role: (last[role] - first[role]) / span for role in roles}
    figures = {
        "mode": "realtime" if args.realtime else "lockstep", "rate": args.rate,
        "trials": run, "steps": sum(r.steps for r in results), "wall_s": wall,
        "trials_per_s": run / wall,
        "failed": sum(r.outcome != "completed" for r in results),
        "missed_deadlines": sum(r.missed_deadlines for r in results),
        "in_bag": len(ended), "lost": run - len(ended),
        "duplicated": sum(1 for t in ended.values() if t.ended_count > 1 or t.attempts > 1),
        "rss_kib": samples, f"rss_growth_kib_per_{per:g}_{unit}": growth}
    print(f"{run} trials, {figures['steps']} steps in {wall:.0f} s "
          f"({figures['mode']}{f' at {args.rate:g} Hz' if args.realtime else ''}); in the "
          f"bag: {len(ended)} trials, {figures['lost']} lost, {figures['duplicated']} "
          f"duplicated; failed {figures['failed']}; missed deadlines "
          f"{figures['missed_deadlines']}; RSS growth per {per:g} {unit} after the first "
          "sample (KiB): " + ", ".join(f"{role} {kib:+.0f}" for role, kib in growth.items()))
    print(json.dumps(figures, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
