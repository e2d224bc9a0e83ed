"""What the protocol's step of diagnosis delay costs, and what is left when the loop waits.

The loop waits for each verdict on its own measurement with ``diagnosis_wait``.

MPC + estimator at sensor noise 0.02, each trial run as an in-process campaign runs it
(``campaign.in_process.simulate_trial``: the same values as the campaign's trials.csv),
told by the diagnoser (its verdict on step k counts from step k + 1), by the diagnoser
waited for (from step k), and by the oracle on time and told one and two steps late, on
two sets of trials:

- the diagnosis campaign's 44 (``src/c130_bringup/config/diagnosis.yaml``'s faults, seed
  and draw);
- leaks and pump failures from step 0 (six leaks, T1 and T2 pump failures), ``--seeds``
  plant seeds each (50: 400 trials).

It prints each arm's mean maximum imbalance and the paired differences with their 95%
intervals (``metrics.paired_difference``).

    source ros2_ws/setup.bash && python bench/diagnosis_wait.py [--seeds 50]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import yaml

from c130_bringup.campaign.in_process import simulate_trial
from c130_bringup.experiment.config import load_campaign
from c130_fuel_sim import faults, metrics

CONFIG = Path(__file__).resolve().parents[1] / "src/c130_bringup/config/diagnosis.yaml"
FROM_STEP_0 = ["leak T1", "leak T2", "leak TLA", "leak TRA", "leak T3", "leak T4",
               "pump_failure T1", "pump_failure T2"]
LOOP = {"controller": "mpc", "noise": 0.02, "estimator": "kalman"}
ARMS = {"diagnoser": {"diagnosis": "diagnoser"},
        "waited for": {"diagnosis": "diagnoser", "diagnosis_wait": True},
        "oracle": {}, "oracle 1 late": {"detection_delay": 1},
        "oracle 2 late": {"detection_delay": 2}}
DIFFERENCES = [("diagnoser", "waited for"), ("diagnoser", "oracle"), ("waited for", "oracle"),
               ("oracle 1 late", "oracle"), ("waited for", "oracle 1 late"),
               ("oracle 2 late", "oracle 1 late")]


def max_imbalances(campaign) -> dict[str, list[float]]:
    """Each arm's maximum imbalance, trial by trial."""
    found = {}
    for arm, condition in zip(ARMS, campaign.conditions, strict=True):
        found[arm] = [metrics.max_imbalance(metrics.imbalance_series(simulate_trial(
            condition, faults.parse(scenario), campaign.seed + trial, campaign.seed
        ).true_levels)) for trial, scenario in enumerate(campaign.trial_faults(
            condition.trials))]
    return found


def report(title: str, found: dict[str, list[float]]) -> None:
    print(f"{title}: {len(found['oracle'])} trials, mean maximum imbalance")
    for arm, values in found.items():
        print(f"  {arm:14s} {sum(values) / len(values):7.3f}")
    for first, second in DIFFERENCES:
        mean, low, high = metrics.paired_difference(found[first], found[second])
        print(f"  {first} - {second}: {mean:+.3f} [{low:+.3f}, {high:+.3f}]")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50,
                        help="plant seeds of each fault from step 0 (default 50)")
    parser.add_argument("--out", type=Path, default=Path("/tmp/diagnosis_wait"),
                        help="where the two campaign files are written")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    diagnosis = yaml.safe_load(CONFIG.read_text())
    sets = {"the diagnosis campaign's trials at sigma 0.02": {
                key: diagnosis[key] for key in ("trials", "seed", "fault_draw", "faults")},
            "leaks and pump failures from step 0": {
                "trials": args.seeds * len(FROM_STEP_0), "seed": diagnosis["seed"],
                "fault_draw": "sequential", "faults": FROM_STEP_0}}
    for n, (title, fields) in enumerate(sets.items()):
        path = args.out / f"set{n}.yaml"
        path.write_text(yaml.safe_dump(fields | {"conditions": [
            LOOP | arm for arm in ARMS.values()]}))
        report(title, max_imbalances(load_campaign(path)))


if __name__ == "__main__":
    main()
