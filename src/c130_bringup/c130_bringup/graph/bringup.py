"""Run one trial of one controller through the whole graph: plant, fault injector,
controller and recorder as separate processes, each started through ``ros2 run`` with a
generated params file.

    ros2 run c130_bringup bringup --controller mpc --fault 2 --noise 0.05 --bag runs/one
    ros2 run c130_bringup bringup --controller mpc --fault "pump_failure T1 + leak T4"
    ros2 run c130_bringup bringup --controller mpc --fault 2 --live [--rate 4] [--trials 3]
    ros2 run c130_bringup bringup --controller mpc --fault 2 --plant-dt 0.25 --control-period 1

It prints the trial's metrics (with ``--diagnosis diagnoser``, what the diagnoser said of
it and after which step; with a prognoser, the end it predicted), where the bag and the nodes' logs are, and every line a node
logged at level ERROR (a refused publisher, say: the trial runs on without it); it exits
non-zero if any node failed. Ctrl-C at any moment stops every process (SIGINT, then
SIGTERM, then SIGKILL) and leaves a readable bag.
``--live`` adds the live node (Foxglove WebSocket and the page in the browser) and runs
the trials in realtime at ``--rate`` steps per second, so that a person can follow them.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.experiment.conditions import (
    DIAGNOSES,
    ESTIMATORS,
    PAPER_FAULTS,
    Condition,
    TimeError,
    condition_time,
)
from c130_bringup.graph.graph import Graph
from c130_bringup.graph.launcher import error_lines
from c130_bringup.graph.processes import sigterm_as_interrupt
from c130_bringup.graph.roles import GraphFailed
from c130_bringup.live.server import PARAMETERS as LIVE_PARAMETERS
from c130_fuel_sim import faults, helptext, parameters, protocol
from c130_fuel_sim.scenarios import diagnosis_rule
from c130_ftc_controllers import registry

#: Realtime steps per second with --live: a trial of 25-31 steps takes 6-8 s.
LIVE_RATE = 4.0


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="bringup", description=helptext.summary(__doc__))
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
    timing = parser.add_argument_group("time (model.md, \"Time\")")
    timing.add_argument("--plant-dt", "--dt", dest="plant_dt", type=float, default=1.0,
                      help="simulated seconds per plant substep (default 1; --dt is its "
                      "older name)")
    timing.add_argument("--control-period", type=float, default=0.0, help="simulated seconds "
                      "between measurements, a whole multiple of --plant-dt (default: one "
                      "substep)")
    timing.add_argument("--command-delay", type=float, default=0.0, help="simulated seconds "
                      "from a measurement to when the command answering it applies")
    timing.add_argument("--compute-scale", type=float, default=0.0, help="a command also "
                      "waits this many times its decision's wall time (0: compute is free)")
    timing.add_argument("--evaluation-budget", type=int, default=0, help="the most model "
                      "evaluations a decision may spend (0: no budget; a controller refuses "
                      "one below its least decision, naming it)")
    predicts = parser.add_mutually_exclusive_group()
    predicts.add_argument("--prognoser", choices=("none", "ours"), default="none",
                          help="ours: our prognoser node predicts the trial's end on "
                          "/fuel/prognosis (a twin of our controller: not with --command)")
    predicts.add_argument("--prognoser-command", default="", help="the command that starts "
                          "a prognoser node of your own (it publishes /fuel/prognosis)")
    parser.add_argument("--estimator", choices=ESTIMATORS, default="none",
                        help="kalman: the controller acts on the estimator node's estimates")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--params", help="a params file applied to every node after ours")
    parser.add_argument("--bag", help="bag directory (default runs/bringup-<time>/bag)")
    parser.add_argument("--trials", type=int, default=1, help="trials one after another")
    live = parser.add_argument_group("the live view")
    live.add_argument("--live", action="store_true", help="start the live node (Foxglove "
                      "WebSocket and the page) and run the trials in realtime")
    live.add_argument("--rate", type=float, default=LIVE_RATE, help="with --live: steps per "
                      f"wall-clock second (default {LIVE_RATE:g})")
    defaults = {p.name: p.default for p in LIVE_PARAMETERS}
    live.add_argument("--port", type=int, default=defaults["port"],
                      help=f"the Foxglove WebSocket port (default {defaults['port']})")
    live.add_argument("--http-port", type=int, default=defaults["http_port"],
                      help=f"the page's port (default {defaults['http_port']})")
    live.add_argument("--address", default=defaults["address"],
                      help=f"where they listen (default {defaults['address']})")
    args = parser.parse_args(argv)
    if args.trials < 1:
        parser.error("--trials must be >= 1")
    bounds = next(p.bounds for p in parameters.PLANT if p.name == "rate")
    assert bounds is not None  # the plant's table bounds its rate
    low, high = bounds
    if not low <= args.rate <= high:
        parser.error(f"--rate must be in [{low:g}, {high:g}]")
    for name in ("port", "http_port"):
        if not 0 <= getattr(args, name) <= 65535:
            parser.error(f"--{name.replace('_', '-')} must be a port (0-65535)")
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
    try:
        args.time = condition_time(args.plant_dt, args.control_period, args.command_delay,
                                   args.compute_scale, own_command=bool(args.command),
                                   process_noise=args.noise_mode == "process" and args.noise > 0)
    except TimeError as err:
        parser.error(f"--{err.key.replace('_', '-')}: {err.message}")
    if args.evaluation_budget < 0 or (args.evaluation_budget and args.command):
        parser.error(f"--evaluation-budget {args.evaluation_budget}: "
                     + ("a node of your own takes its own parameters" if args.command
                        else "must be 0 (no budget) or more"))
    if args.prognoser == "ours" and args.command:
        parser.error("--prognoser ours predicts under a twin of our controller; a node of "
                     "your own (--command) has none: use --prognoser-command")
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
                          **args.time, rate=args.rate if args.live else 0.0,
                          params=(("evaluation_budget", args.evaluation_budget),)
                          if args.evaluation_budget else (),
                          command=args.command or "", estimator=args.estimator,
                          diagnosed_fault=args.diagnosed_fault, diagnosis=args.diagnosis,
                          prognoser="user" if args.prognoser_command else args.prognoser,
                          prognoser_command=args.prognoser_command)
    domain_id = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    live = {"address": args.address, "port": args.port, "http_port": args.http_port} \
        if args.live else None
    graph = Graph(condition, run_dir, domain_id, args.seed, args.faults,
                  "random" if args.fault == "random" else "sequential",
                  params_file=args.params, bag=args.bag, live=live)
    results, error = [], ""
    sigterm_as_interrupt()
    try:
        with graph:
            if args.live:
                host = "127.0.0.1" if args.address == "0.0.0.0" else args.address
                print(f"bringup: live view: the page on http://{host}:{args.http_port}/, "
                      f"Foxglove or Lichtblick on ws://{host}:{args.port} (docs/foxglove/"
                      f"c130.json is a layout); {args.rate:g} steps/s", flush=True)
            for _ in range(args.trials):
                results.append(graph.run_trial())
                report(results[-1], args)
            graph.settle()
    except GraphFailed as err:
        error = str(err)
    except KeyboardInterrupt:
        print(f"\nbringup: interrupted; every node stopped, bag in {graph.bag}, the nodes' "
              f"logs in {graph.logs}", file=sys.stderr)
        sys.exit(130)
    if results and (condition.diagnosis.by_diagnoser or condition.prognoser != "none"):
        for trial in recorded_trials(Bag(graph.bag)):
            if condition.diagnosis.by_diagnoser:
                print(verdicts(trial))
            if condition.prognoser != "none":
                print(predictions(trial))
    for rerun in graph.reruns:
        print(f"bringup: trial {rerun['trial']} ran again: {rerun['why']}", file=sys.stderr)
    for role, code in graph.died.items():
        print(f"bringup: {role} died (exit code {code}); see {graph.logs}", file=sys.stderr)
    for log, line in error_lines(graph.logs):
        print(f"bringup: {graph.logs / log}: {line}", file=sys.stderr)
    if error:
        print(f"bringup: {error}", file=sys.stderr)
    print(f"logs: {graph.logs}")
    if not results:
        sys.exit(1)
    print(f"bag: {graph.bag}")
    sys.exit(0 if len(results) == args.trials and not error and not graph.died and
             all(r.outcome == "completed" for r in results) else 1)


def report(result, args) -> None:
    print(f"trial {result.trial}: {args.controller}, {result.fault}, seed "
          f"{result.seed}, noise {args.noise} ({args.noise_mode}), density {args.density}: "
          f"{result.steps} steps ({result.duration:g} s), max imbalance {result.max_imbalance:.2f}, total imbalance "
          f"{result.total_imbalance:.2f}, stranded fuel {result.stranded_fuel:.2f}, "
          f"missed deadlines {result.missed_deadlines}, "
          f"{result.outcome}{' (' + result.reason + ')' if result.reason else ''}", flush=True)


def verdicts(trial) -> str:
    """What the diagnoser said of a recorded trial: each verdict that differs from the one
    before it, with the step whose measurement it was decided on."""
    said, last = [], None
    for step, scenario in trial.told():
        if scenario != last:
            said.append(f"{scenario} " + ("at the start" if step is None
                                          or step < 0 else f"after step {step}"))
            last = scenario
    return (f"trial {trial.number}: the diagnoser said "
            + ("; ".join(said) if said else "nothing") + f" (the truth: {trial.scenario})")


def predictions(trial) -> str:
    """What the prognoser predicted of a recorded trial's end: at its first measurement,
    halfway and at its last, against the end it had."""
    if not len(trial.prognoses) or trial.ended is None:
        return f"trial {trial.number}: the prognoser predicted nothing"
    end = float(trial.ended["duration"])
    column = 1 + protocol.PROGNOSIS_CHANNELS.index("end_time")
    said = [f"{row[column]:.1f} s at {row[0]:g} s" for row in
            trial.prognoses[[0, len(trial.prognoses) // 2, -1]]]
    return (f"trial {trial.number}: the prognoser predicted its end at " + ", ".join(said)
            + f" (it ended at {end:g} s)")
