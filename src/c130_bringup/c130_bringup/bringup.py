"""One trial of one controller through the whole graph: plant, fault injector,
controller and recorder as separate processes, each started through ``ros2 run ...
--ros-args --params-file ...``.

    ros2 run c130_bringup bringup --controller mpc --fault 2 --noise 0.05 --bag runs/one
    ros2 run c130_bringup bringup --controller mpc --fault "pump_failure T1 + leak T4"

It prints the trial's metrics and exits non-zero if any node failed. Ctrl-C at any
moment stops every process (SIGINT, then SIGTERM, then SIGKILL) and leaves a readable bag.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from c130_fuel_sim import faults
from c130_fuel_sim.scenarios import diagnosis_rule
from c130_ftc_controllers import registry

from .experiment import DIAGNOSES, ESTIMATORS, PAPER_FAULTS, Condition
from .graph import Graph, GraphFailed, sigterm_as_interrupt


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="bringup", description=__doc__.splitlines()[0])
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--controller", help="a controller by name: "
                       + ", ".join(sorted(registry.controllers())))
    which.add_argument("--command", help="the command that starts a controller node of your "
                       "own (any node that speaks the topic contract)")
    parser.add_argument("--label", default="external", help="the name --command's node "
                        "goes by in the results")
    parser.add_argument("--fault", default="random", help="the scenario: a paper fault "
                        "number (0 none, 1-6 a leak in T1 T2 TLA TRA T3 T4), a scenario "
                        "string such as 'pump_failure T1 + leak T4 onset=5', or random (one "
                        "of the paper's seven)")
    parser.add_argument("--diagnosed-fault", default="truth", help="what the fault injector "
                        "tells the controller: truth, neighbour, nominal, or a scenario")
    parser.add_argument("--diagnosis", choices=DIAGNOSES, default="oracle", help="oracle: "
                        "the fault injector tells it; diagnoser: a diagnoser node finds it in "
                        "the data; none: nobody (told no fault)")
    parser.add_argument("--noise", type=float, default=0.0, help="noise sigma")
    parser.add_argument("--noise-mode", choices=("sensor", "process"), default="sensor")
    parser.add_argument("--density", type=float, default=None,
                        help="sampling density rho (the controller's default if not given)")
    parser.add_argument("--dt", type=float, default=1.0,
                        help="simulated seconds per step, for the plant and the controller")
    parser.add_argument("--estimator", choices=ESTIMATORS, default="none",
                        help="kalman: the controller acts on the estimator node's estimates")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--params", help="a params file applied to every node after ours")
    parser.add_argument("--bag", help="bag directory (default runs/bringup-<time>/bag)")
    args = parser.parse_args(argv)
    if args.command:
        args.controller = args.label
        defaults = {}
    else:
        try:
            defaults = registry.defaults(args.controller)
        except registry.UnknownController as err:
            parser.error(f"--controller: {err}")
    density = args.density if args.density is not None else defaults.get("density", 1.0)
    if not 0 < density <= 1 or (density != 1.0 and "density" not in defaults):
        parser.error(f"--density {density}: {args.controller} takes "
                     + ("a density in (0, 1]" if "density" in defaults else "no density"))
    if not 0 <= args.noise <= 1:
        parser.error("--noise must be in [0, 1]")
    low, high = registry.COMMON_DT.bounds
    if not low <= args.dt <= high:
        parser.error(f"--dt must be in [{low}, {high}]")
    args.density = density
    try:
        args.faults = list(PAPER_FAULTS) if args.fault == "random" else [
            faults.canonical(args.fault)]
        args.diagnosed_fault = diagnosis_rule(args.diagnosed_fault)
    except faults.FaultError as err:
        parser.error(str(err))
    return args


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    run_dir = Path(args.bag).parent if args.bag else \
        Path("runs") / time.strftime(f"bringup-%Y%m%d-%H%M%S-{args.controller}")
    condition = Condition(0, args.controller, args.noise, args.noise_mode, args.density, 1,
                          dt=args.dt, command=args.command or "", estimator=args.estimator,
                          diagnosed_fault=args.diagnosed_fault, diagnosis=args.diagnosis)
    domain_id = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    graph = Graph(condition, run_dir, domain_id, args.seed, args.faults,
                  "random" if args.fault == "random" else "sequential",
                  params_file=args.params, bag=args.bag)
    result, error = None, ""
    sigterm_as_interrupt()
    try:
        with graph:
            result = graph.run_trial()
            graph.settle()
    except GraphFailed as err:
        error = str(err)
    except KeyboardInterrupt:
        print(f"\nbringup: interrupted; every node stopped, bag in {graph.bag}", file=sys.stderr)
        sys.exit(130)
    for rerun in graph.reruns:
        print(f"bringup: trial {rerun['trial']} ran again: {rerun['why']}", file=sys.stderr)
    for role, code in graph.died.items():
        print(f"bringup: {role} died (exit code {code}); see {graph.logs}", file=sys.stderr)
    if result is None:
        print(f"bringup: {error}", file=sys.stderr)
        sys.exit(1)
    print(f"trial {result.trial}: {args.controller}, {result.fault}, seed "
          f"{result.seed}, noise {args.noise} ({args.noise_mode}), density {args.density}: "
          f"{result.steps} steps, max imbalance {result.max_imbalance:.2f}, total imbalance "
          f"{result.total_imbalance:.2f}, stranded fuel {result.stranded_fuel:.2f}, "
          f"missed deadlines {result.missed_deadlines}, "
          f"{result.outcome}{' (' + result.reason + ')' if result.reason else ''}")
    print(f"bag: {graph.bag}")
    sys.exit(0 if result.outcome == "completed" and not graph.died else 1)
