"""What the diagnoser costs: its decision per step in-process (ms and model evaluations,
counted as a controller's are), and the closed loop through DDS with it against without
it (plant + MPC + estimator + recorder, lockstep: the same graph told by the oracle, and
told by the diagnoser node), measured in turns in one run so both see the same moments
of a shared, noisy machine.

    source ros2_ws/setup.bash && python bench/diagnoser.py [--trials 40] [--segments 4]

The last line of output is one JSON object with the figures.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import replace

import numpy as np

from c130_bringup.experiment.conditions import Condition
from c130_bringup.graph.domains import claimed_domain_id
from c130_bringup.graph.graph import Graph
from c130_fuel_sim import faults, model
from c130_fuel_sim.plant import FuelPlant, NoiseSpec
from c130_ftc_controllers.diagnoser import Diagnoser, DiagnoserConfig

SCENARIOS = ("none", "leak T1", "leak T3 onset=5", "pump_failure T2",
             "leak T1 + sensor_stuck T4", "leak T2 + valve_stuck_closed V2")


def decision_cost(sigma: float, trials: int) -> dict:
    """The diagnoser's cost a step, over trials flown with every valve open."""
    ms, evaluations = [], []
    for trial in range(trials):
        plant = FuelPlant(NoiseSpec(sigma), scenario=faults.parse(SCENARIOS[trial % 6]),
                          seed=trial)
        core = Diagnoser(DiagnoserConfig(sensor_noise_sigma=sigma))
        while True:
            told = core.observe(plant.measure(), plant.valves, plant.step_index)
            ms.append(told.decision_ms)
            evaluations.append(told.model_evaluations)
            if plant.done:
                break
            plant.step(model.ACTIONS[-1])
    return {"decision_ms_mean": float(np.mean(ms)), "decision_ms_p50": float(np.median(ms)),
            "decision_ms_p99": float(np.percentile(ms, 99)),
            "model_evaluations_per_step": float(np.mean(evaluations))}


def loops(trials: int, segments: int) -> dict:
    """Lockstep steps per second of the two graphs, in turns."""
    base = Condition(0, "mpc", noise=0.02, trials=trials, estimator="kalman")
    arms = {"oracle": base, "diagnoser": replace(base, diagnosis="diagnoser")}
    steps = {arm: 0 for arm in arms}
    seconds = {arm: 0.0 for arm in arms}
    with tempfile.TemporaryDirectory() as directory, \
            claimed_domain_id() as one, claimed_domain_id() as other:
        graphs = {arm: Graph(condition, f"{directory}/{arm}", domain, seed=0,
                             faults=list(SCENARIOS), fault_draw="sequential")
                  for (arm, condition), domain in zip(arms.items(), (one, other))}
        for graph in graphs.values():
            graph.__enter__()
        try:
            for _ in range(segments):
                for arm, graph in graphs.items():
                    began = time.perf_counter()
                    for _ in range(trials // segments):
                        result = graph.run_trial()
                        assert result.outcome == "completed", result.reason
                        steps[arm] += result.steps
                    seconds[arm] += time.perf_counter() - began
        finally:
            for graph in graphs.values():
                graph.close()
    rates = {arm: steps[arm] / seconds[arm] for arm in arms}
    return {"loop_steps_per_s_oracle": rates["oracle"],
            "loop_steps_per_s_diagnoser": rates["diagnoser"],
            "loop_ratio": rates["diagnoser"] / rates["oracle"]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=40, help="trials of each loop")
    parser.add_argument("--segments", type=int, default=4)
    args = parser.parse_args(argv)
    figures = {f"sigma{sigma:g}": decision_cost(sigma, 60) for sigma in (0.0, 0.02, 0.05)}
    for name, cost in figures.items():
        print(f"diagnoser decision, {name}: {cost['decision_ms_mean']:.3f} ms mean (p50 "
              f"{cost['decision_ms_p50']:.3f}, p99 {cost['decision_ms_p99']:.2f}), "
              f"{cost['model_evaluations_per_step']:.0f} model evaluations a step")
    figures |= loops(args.trials, args.segments)
    print(f"closed loop (MPC + estimator, sigma 0.02) through DDS: "
          f"{figures['loop_steps_per_s_oracle']:.0f} steps/s told by the oracle, "
          f"{figures['loop_steps_per_s_diagnoser']:.0f} with the diagnoser node: ratio "
          f"{figures['loop_ratio']:.2f} (target >= 0.90: "
          f"{'met' if figures['loop_ratio'] >= 0.9 else 'MISSED'})")
    print(json.dumps(figures, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
