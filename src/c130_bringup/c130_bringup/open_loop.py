"""One open-loop trial through the plant and fault-injector nodes (no controller: the
plant, in real time, holds every valve closed), with its imbalance printed.

    ros2 run c130_bringup open_loop --fault 1 [--noise 0.02] [--noise-mode sensor]
"""
from __future__ import annotations

import argparse
import os
import sys

from c130_fuel_sim import metrics

from .processes import NodeProcess, ros_args
from .trial_client import TrialClient, TrialError, ros_session


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="open_loop", description=__doc__.splitlines()[0])
    parser.add_argument("--fault", type=int, choices=range(7), default=1,
                        help="0 no leak, 1-6 leak in T1 T2 TLA TRA T3 T4")
    parser.add_argument("--noise", type=float, default=0.0, help="noise sigma")
    parser.add_argument("--noise-mode", choices=("sensor", "process"), default="sensor")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rate", type=float, default=20.0, help="plant steps per second")
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    domain_id = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    nodes = [
        NodeProcess("c130_fuel_sim", "plant", ros_args({
            "mode": "realtime", "rate": args.rate, "autostart": False, "seed": args.seed,
            "noise_sigma": args.noise, "noise_mode": args.noise_mode})),
        NodeProcess("c130_fuel_sim", "fault_injector", ros_args({"fault": args.fault})),
    ]
    for node in nodes:
        node.start()
    try:
        with ros_session(domain_id) as session:
            client = session.add(TrialClient)
            client.wait_ready()
            started = client.start_trial()
            trial = int(started["trial"])
            ended = client.wait_trial_end(trial, timeout=60.0)
            result = metrics.trial_metrics(client.trial_levels(trial))
    except (TrialError, KeyboardInterrupt) as err:
        print(f"open_loop: {err or 'interrupted'}", file=sys.stderr)
        result = None
    finally:
        codes = {node.name: node.stop() for node in nodes}
    failed = {name: code for name, code in codes.items() if code not in (0, -2)}
    for name, code in failed.items():
        print(f"open_loop: {name} exited with {code}", file=sys.stderr)
    if result is None:
        sys.exit(1)
    print(f"open-loop trial, fault {ended['fault']} ({ended['tank']}), seed {ended['seed']}, "
          f"noise {ended['noise_sigma']} ({ended['noise_mode']}): {result['steps']} steps, "
          f"max imbalance {result['max_imbalance']:.2f}, "
          f"total imbalance {result['total_imbalance']:.2f}")
    sys.exit(1 if failed else 0)
