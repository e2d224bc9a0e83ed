"""Decision time of every controller at the paper's Table 1 parameters, in-process and as
a node over DDS, with model evaluations per step and whole trials per second; the model's
substeps in a batch (``model.period``) beside its steps (``model.step``); and one-step MPC
in time, 100 substeps a control period.

    source ros2_ws/setup.bash && python bench/controllers.py [--trials 14] [--node-trials 7]

Run it on an idle machine: every figure is measured in this one run, side by side, and
the last line of output is one JSON object with all of them.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
import tracemalloc

import numpy as np

from c130_fuel_sim import contract, model, protocol
from c130_fuel_sim.plant import FuelPlant, run_trial
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import simulate
from c130_ftc_controllers.controller import trial_seed
from c130_ftc_controllers.mpc import MpcConfig, plan
from c130_ftc_controllers.prediction import PredictionModel

TARGETS_MS = {"mpc_p50": 0.3, "online_rl_exploring_p50": 5.0, "offline_startup_max": 500.0}
TARGET_TRIALS_PER_S = 20.0
#: At least (issue 30): the model's substeps in a batch, and one-step MPC in time.
TARGETS_AT_LEAST = {"period_state_substeps_per_s": 20e6, "mpc_in_time_trials_per_s": 100.0}


def in_process(kind: str, trials: int, **params) -> dict:
    """Time every decision of ``trials`` trials (faults 0-6 in turn)."""
    times, evaluations, startup = [], [], []
    started = time.perf_counter()
    for trial in range(trials):
        run = simulate(registry.build(kind, **params), model.paper_scenario(trial % 7), plant_seed=trial)
        startup.append(run.decision_ms[0])
        times.extend(run.decision_ms[1:])
        evaluations.extend(d.model_evaluations for d in run.decisions)
    wall = time.perf_counter() - started
    return {"p50_ms": float(np.percentile(times, 50)), "p99_ms": float(np.percentile(times, 99)),
            "first_step_max_ms": float(max(startup)),
            "evaluations_per_step": float(np.mean(evaluations)),
            "trials_per_s": trials / wall}


def mpc_horizons(decisions_per_horizon=(20, 10, 5, 1)) -> dict:
    """One MPC decision at horizon N = 1..4 from states of a leak trial: its time, model
    evaluations and peak memory (tracemalloc: numpy's buffers included)."""
    states = simulate(registry.build("mpc"), "leak T2").true_levels
    figures = {}
    for horizon, count in enumerate(decisions_per_horizon, start=1):
        config, times, spent = MpcConfig(horizon=horizon), [], []
        tracemalloc.start()
        for levels in states[:count]:
            predict = PredictionModel(model.parse("leak T2"))
            started = time.perf_counter()
            plan(levels, predict, config, np.random.default_rng(0))
            times.append((time.perf_counter() - started) * 1e3)
            spent.append(predict.evaluations)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        figures[horizon] = {"decisions": count, "p50_ms": float(np.median(times)),
                            "max_ms": float(max(times)), "evaluations": float(np.mean(spent)),
                            "peak_mib": peak / 2**20}
        print(f"mpc horizon {horizon}: {figures[horizon]['p50_ms']:9.1f} ms a decision "
              f"(max {figures[horizon]['max_ms']:.1f}), {figures[horizon]['evaluations']:11.0f} "
              f"evaluations, peak {figures[horizon]['peak_mib']:7.1f} MiB", flush=True)
    return figures


def model_kernels(states: int = 1024, substeps: int = 100, rounds: int = 20) -> dict:
    """The model on a batch of ``states`` (random levels and valves, a T2 leak): one step
    of each (``model.step``, the paper's substep a decision) and a control period of
    ``substeps`` substeps of 0.01 (``model.period``, what a look-ahead in time runs),
    measured in turns, the best of ``rounds`` of each."""
    rng = np.random.default_rng(0)
    levels = rng.uniform(40.0, 100.0, (states, model.N_TANKS))  # none ends within 1 s
    valves = model.ACTIONS[rng.integers(len(model.ACTIONS), size=states)]
    effects = model.parse("leak T2").effects()
    best = {"step": np.inf, "period": np.inf}
    for _ in range(rounds + 1):  # the first round compiles nothing but warms the caches
        for name, call in (("step", lambda: model.step(levels, valves, effects, 1.0)),
                           ("period", lambda: model.period(levels, valves, effects, 0.01,
                                                           substeps))):
            started = time.perf_counter()
            call()
            best[name] = min(best[name], time.perf_counter() - started)
    figures = {"states": states, "substeps": substeps,
               "step_state_steps_per_s": states / best["step"],
               "period_state_substeps_per_s": states * substeps / best["period"]}
    print(f"model at N = {states}: step {figures['step_state_steps_per_s'] / 1e6:.1f}M "
          f"state-steps/s, period of {substeps} substeps "
          f"{figures['period_state_substeps_per_s'] / 1e6:.1f}M state-substeps/s", flush=True)
    return figures


def mpc_in_time(trials: int, plant_dt: float = 0.01, control_period: float = 1.0) -> dict:
    """Whole trials of one-step MPC at ``plant_dt`` with a decision every
    ``control_period`` (faults 0-6 in turn, noiseless), the loop closed on ``FuelPlant``
    as the in-process harness closes it."""
    def trial(number):
        controller = registry.build("mpc", dt=plant_dt, control_period=control_period)
        scenario = model.paper_scenario(number % 7)
        controller.reset(trial_seed(0, number))
        controller.diagnose(scenario)
        plant = FuelPlant(plant_dt=plant_dt, scenario=scenario, seed=number,
                          control_period=control_period)
        times = []

        def policy(measured, step_index):
            started = time.perf_counter()
            valves = controller.act(measured, step_index).valves
            times.append(time.perf_counter() - started)
            return valves
        run_trial(plant, policy)
        return times

    trial(0)  # the first PredictionModel and plant of the process
    started = time.perf_counter()
    times = [t for number in range(trials) for t in trial(number)]
    wall = time.perf_counter() - started
    figures = {"plant_dt": plant_dt, "control_period": control_period,
               "decision_p50_ms": float(np.percentile(times, 50)) * 1e3,
               "trials_per_s": trials / wall}
    print(f"mpc at plant_dt {plant_dt}, control period {control_period}: "
          f"{figures['trials_per_s']:.1f} trials/s, decision p50 "
          f"{figures['decision_p50_ms']:.3f} ms", flush=True)
    return figures


def as_node(kind: str, trials: int, domain_id: int) -> dict:
    """Decision times the node itself reports on /controller/decisions, over DDS."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from c130_bringup.graph.processes import NodeProcess, ros_args, wait_for
    from c130_bringup.graph.trial_client import TrialClient, ros_session

    class Decisions(Node):
        def __init__(self, **kwargs):
            super().__init__("bench_decisions", **kwargs)
            self.rows = []
            self.create_subscription(JointState, protocol.DECISIONS,
                                     lambda m: self.rows.append(list(m.position)),
                                     contract.COMPLETE_QOS)

    env = {"ROS_DOMAIN_ID": str(domain_id)}
    nodes = [NodeProcess("c130_fuel_sim", "plant", ros_args({"autostart": False,
                                                             "command_timeout": 30.0}), env),
             NodeProcess("c130_fuel_sim", "fault_injector",
                         ros_args({"draw": "sequential"}), env),
             NodeProcess("c130_ftc_controllers", kind, [], env)]
    for node in nodes:
        node.start()
    try:
        with ros_session(domain_id) as session:
            decisions = session.add(Decisions)
            client = session.add(TrialClient)
            client.wait_ready()
            started = time.perf_counter()
            steps = 0
            for _ in range(trials):
                trial = int(client.start_trial()["trial"])
                steps += int(client.wait_trial_end(trial, 120.0)["steps"])
            wall = time.perf_counter() - started
            wait_for(lambda: len(decisions.rows) >= steps, 10.0)
            rows = np.array(decisions.rows)
    finally:
        for node in nodes:
            node.stop()
    return {"p50_ms": float(np.percentile(rows[:, 1], 50)),
            "p99_ms": float(np.percentile(rows[:, 1], 99)),
            "evaluations_per_step": float(rows[:, 2].mean()),
            "closed_loop_steps_per_s": steps / wall}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=28, help="in-process trials each")
    parser.add_argument("--node-trials", type=int, default=7, help="trials each over DDS")
    args = parser.parse_args(argv)
    domain_id = int(os.environ.get("ROS_DOMAIN_ID", "97"))

    figures = {}
    for kind in sorted(registry.BUILT_IN):
        figures[kind] = {"in_process": in_process(kind, args.trials)}
        if args.node_trials:
            figures[kind]["node"] = as_node(kind, args.node_trials, domain_id)
        row = figures[kind]
        line = (f"{kind:11s} in-process p50 {row['in_process']['p50_ms']:7.3f} ms "
                f"p99 {row['in_process']['p99_ms']:7.3f} ms, "
                f"{row['in_process']['evaluations_per_step']:7.1f} evals/step, "
                f"{row['in_process']['trials_per_s']:7.1f} trials/s")
        if "node" in row:
            line += (f" | node p50 {row['node']['p50_ms']:7.3f} ms p99 "
                     f"{row['node']['p99_ms']:7.3f} ms, "
                     f"{row['node']['closed_loop_steps_per_s']:6.1f} steps/s over DDS")
        print(line, flush=True)

    figures["mpc_horizons"] = mpc_horizons()
    figures["model_kernels"] = model_kernels()
    figures["mpc_in_time"] = mpc_in_time(max(args.trials, 28))
    exploring = in_process("online_rl", args.trials, epsilon=1.0)
    figures["online_rl_exploring"] = exploring
    checks = {
        "mpc_p50": figures["mpc"]["in_process"]["p50_ms"],
        "online_rl_exploring_p50": exploring["p50_ms"],
        "offline_startup_max": figures["offline_rl"]["in_process"]["first_step_max_ms"],
    }
    print(f"online_rl with every step exploring (epsilon = 1): p50 {exploring['p50_ms']:.3f} ms,"
          f" p99 {exploring['p99_ms']:.3f} ms, {exploring['evaluations_per_step']:.0f} evals/step")
    print(f"offline_rl start-up learning, slowest of {min(args.trials, 7)} faults: "
          f"{checks['offline_startup_max']:.1f} ms")
    ratios = {name: value / TARGETS_MS[name] for name, value in checks.items()}
    ratios["slowest_trials_per_s"] = min(figures[k]["in_process"]["trials_per_s"]
                                         for k in registry.BUILT_IN) / TARGET_TRIALS_PER_S
    ratios["period_state_substeps_per_s"] = (figures["model_kernels"]
                                             ["period_state_substeps_per_s"]
                                             / TARGETS_AT_LEAST["period_state_substeps_per_s"])
    ratios["mpc_in_time_trials_per_s"] = (figures["mpc_in_time"]["trials_per_s"]
                                          / TARGETS_AT_LEAST["mpc_in_time_trials_per_s"])
    at_least = {"slowest_trials_per_s", *TARGETS_AT_LEAST}
    for name, ratio in ratios.items():
        verdict = "meets" if (ratio >= 1 if name in at_least else ratio < 1) else "MISSES"
        print(f"{name}: {ratio:.3f} of target ({verdict} it)")
    figures["ratio_to_target"] = ratios
    print(json.dumps(figures, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
