"""The prognoser's cost in-process: the CPU milliseconds of one prognosis (a whole forward
simulation of what is left of the trial, under a twin of the running controller), per
controller and noise, over the paper's six leak trials, the best of a few passes.

    source ros2_ws/setup.bash && python bench/prognoser.py [--passes 3]

CPU time, not wall time, so that a machine shared with other work reads near what an idle
one would; the cost grows with the steps left (the first prognosis of a trial is the
dearest) and with the ensemble (noise: ``members``, 8 by default). The last line of output
is one JSON object.
"""
from __future__ import annotations

import argparse
import json
import time

from c130_bringup.campaign.in_process import predicted, prognoser_of, simulate_trial
from c130_bringup.experiment.conditions import Condition
from c130_fuel_sim import faults

#: (controller, sigma, estimator) of each measurement.
CASES = (("mpc", 0.0, "none"), ("mpc", 0.02, "none"), ("mpc", 0.02, "kalman"),
         ("online_rl", 0.02, "none"), ("neural_rl", 0.02, "none"))


def cost_ms(controller: str, sigma: float, estimator: str, passes: int) -> float:
    """The best pass's CPU ms per prognosis over the paper's leaks 1-6."""
    condition = Condition(0, controller, noise=sigma, trials=1, prognoser="ours",
                          estimator=estimator)
    trials = [(scenario, simulate_trial(condition, scenario, n, 0), n)
              for n, scenario in ((n, faults.parse(faults.canonical(n))) for n in range(1, 7))]
    prognoser = prognoser_of(condition, 0)
    predicted(condition, prognoser, *trials[0])  # the twin's first model, compiled kernels
    best = float("inf")
    for _ in range(passes):
        started, count = time.process_time(), 0
        for scenario, run, seed in trials:
            count += len(predicted(condition, prognoser, scenario, run, seed))
        best = min(best, (time.process_time() - started) / count * 1e3)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--passes", type=int, default=3, help="passes over the six trials")
    args = parser.parse_args()
    found = {}
    for controller, sigma, estimator in CASES:
        name = f"{controller} sigma={sigma:g}" + (" + estimator" if estimator != "none" else "")
        found[name] = round(cost_ms(controller, sigma, estimator, args.passes), 3)
        print(f"{name}: {found[name]} CPU ms a prognosis", flush=True)
    print(json.dumps(found))


if __name__ == "__main__":
    main()
