"""What the order of the start-up episodes does to the paper's RL numbers: every RL
condition of paper.yaml, in-process (a lockstep DDS trial equals its in-process twin),
with episodes one after another (Algorithm 3, the default) and side by side (batched).

    source ros2_ws/setup.bash && python bench/episode_order.py [--trials 30]

Same seeds, faults and noise draws as the DDS campaign. The last line of output is one
JSON object with every figure.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from c130_bringup.campaign.in_process import simulate_trial
from c130_bringup.experiment.config import load_campaign
from c130_fuel_sim import metrics

PAPER = Path(__file__).resolve().parents[1] / "src/c130_bringup/config/paper.yaml"


def run(condition, campaign, faults) -> dict:
    maxima, totals, actions, started = [], [], Counter(), time.perf_counter()
    for k, fault in enumerate(faults):
        trial = simulate_trial(condition, fault, campaign.seed + k, campaign.seed)
        figures = metrics.trial_metrics(trial.true_levels)
        maxima.append(figures["max_imbalance"])
        totals.append(figures["total_imbalance"])
        actions.update(d.action for d in trial.decisions)
    return {"max_imbalance": float(np.mean(maxima)), "total_imbalance": float(np.mean(totals)),
            "all_open_share": actions[63] / sum(actions.values()),
            "configurations": len(actions), "wall_s": time.perf_counter() - started}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=None, help="per condition (paper: 30)")
    args = parser.parse_args(argv)
    campaign = load_campaign(PAPER)
    figures = {}
    print(f"{'condition':48s} {'order':10s} {'max':>7s} {'total':>8s} {'111111':>7s} "
          f"{'configs':>7s} {'s':>6s}")
    for condition in campaign.conditions:
        if condition.controller not in ("offline_rl", "online_rl"):
            continue
        trials = args.trials or condition.trials
        faults = campaign.trial_faults(trials)
        for order in ("sequential", "batched"):
            variant = dataclasses.replace(condition, params=tuple(sorted(
                dict(condition.params, episode_order=order).items())))
            row = figures.setdefault(condition.name, {})[order] = run(variant, campaign, faults)
            print(f"{condition.name:48s} {order:10s} {row['max_imbalance']:7.2f} "
                  f"{row['total_imbalance']:8.1f} {row['all_open_share']:7.1%} "
                  f"{row['configurations']:7d} {row['wall_s']:6.1f}", flush=True)
    print(json.dumps(figures, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
