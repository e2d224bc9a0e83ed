"""Evaluate a campaign from its bags alone: ``trials.csv``, ``summary.csv``, the paper's
figures and ``report.md``, written into the campaign directory.

    ros2 run c130_bringup evaluate runs/paper [more campaign directories ...]

Nothing from the run is needed but ``<DIR>/<condition>/bag``: the condition is read from
the bag's own metadata, the trials from /trial/events, the metrics from the true levels
(/fuel/true_levels), the cost of each decision from /controller/decisions.
"""
from __future__ import annotations

import argparse
import csv
import sys
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from c130_fuel_sim import contract, metrics, model
from c130_ftc_controllers import registry

from .bag_reader import Bag

TRIAL_COLUMNS = ("condition", "controller", "noise", "noise_mode", "density", "epsilon",
                 "trial", "seed", "fault", "steps", "max_imbalance", "total_imbalance",
                 "missed_deadlines", "mean_decision_ms", "evaluations_per_step", "outcome")
SUMMARY_COLUMNS = ("condition", "controller", "noise", "noise_mode", "density", "epsilon",
                   "trials", "excluded", "max_imbalance_mean", "max_imbalance_ci_low",
                   "max_imbalance_ci_high", "total_imbalance_mean", "total_imbalance_ci_low",
                   "total_imbalance_ci_high", "mean_decision_ms", "evaluations_per_step")
#: Published Table 3 (sigma = 0.05, rho = 0.5).
PAPER_TABLE_3 = {"mpc": (147.66, 1972.89), "online_rl": (75.17, 721.57)}


@dataclass
class Trial:
    condition: str
    controller: str
    noise: float
    noise_mode: str
    density: float
    epsilon: float | str
    trial: int
    seed: int
    fault: int
    steps: int
    max_imbalance: float
    total_imbalance: float
    missed_deadlines: int
    mean_decision_ms: float
    evaluations_per_step: float
    outcome: str
    imbalance: np.ndarray = field(repr=False, default=None)
    actions: np.ndarray = field(repr=False, default=None)

    @property
    def counted(self) -> bool:
        """Trials the summary counts: completed, every step answered by the controller."""
        return self.outcome == "completed" and self.missed_deadlines == 0


@dataclass
class Condition:
    name: str
    controller: str
    noise: float
    noise_mode: str
    density: float
    epsilon: float | str
    trials: list[Trial]

    def family(self) -> str:
        """'table1' when every parameter but the noise is the paper's Table 1 value."""
        defaults = registry.defaults(self.controller)
        density = defaults.get("density", 1.0)
        epsilon = defaults.get("epsilon", "")
        same = self.density == density and (self.epsilon == "" or self.epsilon == epsilon)
        return "table1" if same else "other"


def _number(text: str):
    try:
        return float(text)
    except ValueError:
        return text


def read_condition(bag_dir: Path) -> Condition:
    """A condition and its trials, from its bag."""
    bag = Bag(bag_dir)
    starts, ends, levels, decisions = {}, [], {}, {}
    for item in bag.messages([contract.TRIAL_EVENTS, contract.TRUE_LEVELS, contract.DECISIONS]):
        stamp = contract.stamp_ns(item.message.header.stamp)
        if item.topic == contract.TRUE_LEVELS:
            levels[stamp] = contract.read_channels(item.message, model.TANKS)
        elif item.topic == contract.DECISIONS:
            decisions[stamp] = contract.read_channels(item.message, contract.DECISION_CHANNELS)
        else:
            values = contract.find_status(item.message, contract.TRIAL_STATUS)
            if values[""] == contract.TRIAL_STARTED:
                starts[int(values["trial"])] = stamp
            elif values[""] == contract.TRIAL_ENDED:
                ends.append((stamp, values))
    info = {k: _number(v) for k, v in bag.metadata.get("c130_condition", {}).items()}
    if not info:
        raise ValueError(f"{bag_dir}: the bag does not say which condition it recorded")
    condition = Condition(info["condition"], info["controller"], float(info["noise"]),
                          info["noise_mode"], float(info["density"]), info.get("epsilon", ""),
                          [])
    stamps = np.array(sorted(levels))
    for end, values in ends:
        number = int(values["trial"])
        if values["outcome"] == "aborted" or number not in starts:
            continue
        inside = stamps[(stamps >= starts[number]) & (stamps <= end)]
        series = metrics.imbalance_series([levels[s] for s in inside])
        spent = np.array([decisions[s] for s in inside[:-1] if s in decisions]).reshape(-1, 3)
        condition.trials.append(Trial(
            condition.name, condition.controller, condition.noise, condition.noise_mode,
            condition.density, condition.epsilon, number, int(values["seed"]),
            int(values["fault"]), int(values["steps"]), metrics.max_imbalance(series),
            metrics.total_imbalance(series), int(values["missed_deadlines"]),
            float(spent[:, 1].mean()) if len(spent) else float("nan"),
            float(spent[:, 2].mean()) if len(spent) else float("nan"),
            "completed" if len(inside) == int(values["steps"]) + 1 else "incomplete_record",
            series, spent[:, 0].astype(int)))
    return condition


def summarize(condition: Condition) -> dict:
    counted = [t for t in condition.trials if t.counted]
    row = {"condition": condition.name, "controller": condition.controller,
           "noise": condition.noise, "noise_mode": condition.noise_mode,
           "density": condition.density, "epsilon": condition.epsilon,
           "trials": len(counted), "excluded": len(condition.trials) - len(counted)}
    for metric in ("max_imbalance", "total_imbalance"):
        mean, low, high = metrics.mean_ci95([getattr(t, metric) for t in counted])
        row |= {f"{metric}_mean": mean, f"{metric}_ci_low": low, f"{metric}_ci_high": high}
    row["mean_decision_ms"] = float(np.nanmean([t.mean_decision_ms for t in counted])) \
        if counted else float("nan")
    row["evaluations_per_step"] = float(np.nanmean([t.evaluations_per_step for t in counted])) \
        if counted else float("nan")
    return row


def _write_csv(path: Path, columns, rows) -> None:
    with open(path, "w", newline="") as out:
        writer = csv.DictWriter(out, columns, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v)
                             for k, v in row.items()})


def evaluate(directory: Path) -> dict:
    """Read every condition's bag in ``directory``; write the CSVs, figures and report."""
    from . import report  # matplotlib is only needed here

    bags = sorted(p for p in directory.glob("*/bag") if any(p.glob("*.mcap")))
    if not bags:
        raise FileNotFoundError(f"no condition bags under {directory}")
    conditions = [read_condition(bag) for bag in bags]
    trials = [asdict(t) for c in conditions for t in c.trials]
    _write_csv(directory / "trials.csv", TRIAL_COLUMNS, trials)
    summaries = [summarize(c) for c in conditions]
    _write_csv(directory / "summary.csv", SUMMARY_COLUMNS, summaries)
    return report.write(directory, conditions, summaries)


def action_counts(condition: Condition) -> Counter:
    return Counter(int(a) for t in condition.trials if t.counted for a in t.actions)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="evaluate", description=__doc__.splitlines()[0])
    parser.add_argument("directories", nargs="+", metavar="DIR", help="campaign directories")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    status = 0
    for directory in map(Path, args.directories):
        try:
            written = evaluate(directory)
        except (FileNotFoundError, ValueError) as err:
            print(f"evaluate: {err}", file=sys.stderr)
            status = 1
            continue
        print(f"evaluate: {directory}: {written['conditions']} conditions, {written['trials']} "
              f"trials; report: {written['report']}")
    sys.exit(status)
