"""Evaluate a campaign from its bags: ``trials.csv``, ``summary.csv``, the paper's
figures and ``report.md``, written into the campaign directory.

    ros2 run c130_bringup evaluate runs/paper [more campaign directories ...]

The numbers come from ``<DIR>/<condition>/bag`` alone: the condition from the bag's own
metadata, the trials from /trial/events, the metrics from the true levels
(/fuel/true_levels), the cost of each decision from /controller/decisions. What the
campaign planned (``campaign.json``) and how its graph saw each trial (``condition.json``)
say what is missing and why a trial is left out. Nothing is dropped silently: every
trial is a row of ``trials.csv``, and one the summary does not count says why.

It refuses to put together what was not run together: bags of one condition with
different identities, or conditions run with different seeds, faults or code versions.
Exit code 1 when a directory could not be evaluated or its report lists missing or
incomplete conditions (the report is written all the same).
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from c130_bringup.analysis.results import Condition, Trial
from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import RecordedTrial, recorded_trials
from c130_bringup.experiment.identity import identity_changes
from c130_fuel_sim import helptext, metrics, protocol
from c130_fuel_sim.scenarios import diagnosis_rule

TRIAL_COLUMNS = ("condition", "controller", "noise", "noise_mode", "density", "epsilon",
                 "trial", "seed", "fault", "diagnosed", "steps", "max_imbalance",
                 "total_imbalance", "stranded_fuel",
                 "missed_deadlines", "mean_decision_ms", "evaluations_per_step",
                 "mean_response_ms", "max_response_ms", "outcome", "excluded",
                 *metrics.DIAGNOSIS_METRICS, "diagnosis_ms", "diagnosis_evaluations",
                 "malformed_diagnoses")
SUMMARY_COLUMNS = ("condition", "controller", "noise", "noise_mode", "density", "epsilon",
                   "estimator", "detection_delay", "diagnosed_fault", "diagnosis",
                   "planned", "trials", "excluded", "excluded_reasons", "max_imbalance_mean",
                   "max_imbalance_ci_low", "max_imbalance_ci_high", "total_imbalance_mean",
                   "total_imbalance_ci_low", "total_imbalance_ci_high", "stranded_fuel_mean",
                   "stranded_fuel_ci_low", "stranded_fuel_ci_high", "mean_decision_ms",
                   "evaluations_per_step", "mean_response_ms", "max_response_ms",
                   "isolated_share", "false_alarms", "missed", "diagnosis_ms",
                   "diagnosis_evaluations")
#: The identity fields every condition of one report must share.
CAMPAIGN_FIELDS = ("seed", "faults", "fault_draw", "transport", "version")


class EvaluationError(ValueError):
    """Bags that cannot be evaluated together, or at all; the message says which."""


def _number(text: str):
    try:
        return float(text)
    except ValueError:
        return text


def _jobs(text: str) -> int:
    jobs = int(text)
    if jobs < 1:
        raise argparse.ArgumentTypeError(f"--jobs must be at least 1, not {jobs}")
    return jobs


def _graph_failures(condition_dir: Path) -> dict[int, str]:
    """Trials the campaign's graph failed (a controller that died, say), by number."""
    marker = condition_dir / "condition.json"
    if not marker.exists():
        return {}
    return {t["trial"]: t["reason"] for t in json.loads(marker.read_text())["trials"]
            if t["outcome"] != "completed"}


def exclusion(recorded: RecordedTrial, graph_reason: str = "") -> tuple[str, str]:
    """(outcome, why the summary leaves the trial out, or '')."""
    if recorded.ended is None:
        outcome = "no_end_event"
    else:
        outcome = recorded.ended["outcome"]
    reasons = []
    contested = (recorded.ended or {}).get("contested", "")
    if contested:  # its commands may not all be its controller's
        reasons.append(f"contested: {contested}")
    if recorded.controller_errors:
        reasons.append(f"controller refused: {recorded.controller_errors[0]}")
    if graph_reason:
        reasons.append(graph_reason)
    if outcome == "no_end_event":
        reasons.append("no end event in the bag")
    elif outcome != "completed":
        reasons.append(outcome)
    else:
        if recorded.ended_count > 1:
            reasons.append(f"ended {recorded.ended_count} times")
        if len(recorded.true_levels) != int(recorded.ended["steps"]) + 1:
            reasons.append("incomplete record")
        if int(recorded.ended["missed_deadlines"]):
            reasons.append("missed deadlines")
    return outcome, "; ".join(dict.fromkeys(reasons))


def _info(bag: Bag, bag_dir: Path) -> dict:
    list(bag.raw_messages([]))  # the metadata records are read with the file
    info = bag.metadata.get("c130_condition", {})
    if not info:
        raise EvaluationError(f"{bag_dir}: the bag does not say which condition it recorded")
    if "identity" not in info:
        raise EvaluationError(f"{bag_dir}: the bag records no identity (it was made by an "
                              "older version); run its campaign again")
    return info


def read_condition(condition_dir: Path) -> tuple[Condition, dict]:
    """A condition and its trials from its bags, with its identity. Several bags of one
    condition are read as one only if their identities agree."""
    bags = sorted(p for p in condition_dir.glob("bag*") if any(p.glob("*.mcap")))
    opened = [(path, Bag(path)) for path in bags]
    infos = [_info(bag, path) for path, bag in opened]
    digests = {info["identity_digest"] for info in infos}
    if len(digests) > 1:
        changes = identity_changes(json.loads(infos[0]["identity"]),
                                   json.loads(infos[-1]["identity"]))
        raise EvaluationError(f"{condition_dir}: its bags were recorded by different runs "
                              f"({'; '.join(changes[:3])}); they cannot make one row")
    info = {k: _number(v) for k, v in infos[0].items()}
    condition = Condition(info["condition"], info["controller"], float(info["noise"]),
                          info["noise_mode"], float(info["density"]), info.get("epsilon", ""),
                          infos[0]["identity_digest"], [],
                          estimator=info.get("estimator", "none"),
                          horizon=int(info["horizon"]) if info.get("horizon", "") != "" else "",
                          diagnosis=info.get("diagnosis", "oracle"),
                          detection_delay=int(info.get("detection_delay", 0)),
                          diagnosed_fault=diagnosis_rule(infos[0].get("diagnosed_fault", "-1")))
    failures = _graph_failures(condition_dir)
    for _, bag in opened:
        for recorded in recorded_trials(bag):
            condition.trials.append(_trial(condition, recorded,
                                           failures.get(recorded.number, "")))
    return condition, json.loads(infos[0]["identity"])


def _trial(condition: Condition, recorded: RecordedTrial, graph_reason: str) -> Trial:
    outcome, excluded = exclusion(recorded, graph_reason)
    fields = recorded.ended or recorded.started
    series = metrics.imbalance_series(recorded.true_levels)
    stranded = metrics.stranded_fuel(recorded.true_levels)
    spent = recorded.decisions[~np.isnan(recorded.decisions).any(axis=1)]
    responses = np.array([float(ms) for ms in fields.get("response_ms", "").split()])
    return Trial(
        condition.name, condition.controller, condition.noise, condition.noise_mode,
        condition.density, condition.epsilon, recorded.number, int(fields["seed"]),
        recorded.scenario, recorded.diagnosed, int(fields["steps"]),
        metrics.max_imbalance(series) if len(series) else float("nan"),
        metrics.total_imbalance(series) if len(series) else float("nan"), stranded,
        int(fields["missed_deadlines"]),
        float(spent[:, 1].mean()) if len(spent) else float("nan"),
        float(spent[:, 2].mean()) if len(spent) else float("nan"),
        float(responses.mean()) if len(responses) else float("nan"),
        float(responses.max()) if len(responses) else float("nan"),
        outcome, _diagnosis(recorded), excluded, series, spent[:, 0].astype(int))


def _diagnosis(recorded: RecordedTrial) -> dict:
    """The trial's diagnosis metrics, and what a diagnoser's decisions cost a step."""
    found = metrics.diagnosis_metrics(protocol.scenario_of(recorded.ended or recorded.started),
                                      recorded.told())
    costs = []
    for values in recorded.diagnoses:
        try:
            if int(values.get("decided_step", -1)) >= 0:
                costs.append((float(values["decision_ms"]), float(values["model_evaluations"])))
        except (KeyError, ValueError):  # a user's diagnoser need not say what it spent
            continue
    found["diagnosis_ms"], found["diagnosis_evaluations"] = (
        tuple(float(x) for x in np.mean(costs, axis=0)) if costs else ("", ""))
    found["malformed_diagnoses"] = recorded.malformed
    return found


_ROW_FIELDS = tuple(name for name in TRIAL_COLUMNS if name in Trial.__dataclass_fields__)


def _row(trial: Trial) -> dict:
    """A row of trials.csv (the fields by name: ``asdict`` would copy every series)."""
    return {**{name: getattr(trial, name) for name in _ROW_FIELDS}, **trial.diagnosis}


def summarize(condition: Condition) -> dict:
    counted = condition.counted()
    row = {"condition": condition.name, "controller": condition.controller,
           "noise": condition.noise, "noise_mode": condition.noise_mode,
           "density": condition.density, "epsilon": condition.epsilon,
           "estimator": condition.estimator, "detection_delay": condition.detection_delay,
           "diagnosed_fault": condition.diagnosed_fault, "diagnosis": condition.diagnosis,
           "planned": condition.planned if condition.planned is not None else "",
           "trials": len(counted), "excluded": len(condition.trials) - len(counted),
           "excluded_reasons": "; ".join(f"{reason}: {n}" for reason, n in
                                         sorted(condition.exclusions().items()))}
    for metric in ("max_imbalance", "total_imbalance", "stranded_fuel"):
        mean, low, high = metrics.mean_ci95([getattr(t, metric) for t in counted])
        row |= {f"{metric}_mean": mean, f"{metric}_ci_low": low, f"{metric}_ci_high": high}
    for cost in ("mean_decision_ms", "evaluations_per_step", "mean_response_ms"):
        values = [getattr(t, cost) for t in counted]
        row[cost] = float(np.nanmean(values)) if values and not np.isnan(values).all() \
            else float("nan")
    worst = [t.max_response_ms for t in counted if t.max_response_ms == t.max_response_ms]
    row["max_response_ms"] = max(worst) if worst else float("nan")
    # the diagnosis, over every trial recorded (a refused trial was diagnosed all the same)
    told = [t.diagnosis for t in condition.trials if t.diagnosis]
    row["isolated_share"] = float(np.mean([d["isolated"] for d in told])) if told \
        else float("nan")
    row["false_alarms"] = sum(d["false_alarm"] for d in told)
    row["missed"] = sum(d["missed"] for d in told)
    for cost in ("diagnosis_ms", "diagnosis_evaluations"):
        values = [d[cost] for d in told if d[cost] != ""]
        row[cost] = float(np.mean(values)) if values else ""
    return row


def _write_csv(path: Path, columns, rows) -> None:
    """Floats as Python writes them: the shortest text that reads back to the same double."""
    with open(path, "w", newline="") as out:
        writer = csv.DictWriter(out, columns, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(float(v)) if isinstance(v, (float, np.floating)) else v)
                             for k, v in row.items()})


def _check_one_campaign(identities: dict[str, dict]) -> None:
    """Conditions of one report must come from one campaign: same seeds, faults, code."""
    names = list(identities)
    first = {k: identities[names[0]].get(k) for k in CAMPAIGN_FIELDS}
    for name in names[1:]:
        changes = identity_changes(first, {k: identities[name].get(k) for k in CAMPAIGN_FIELDS})
        if changes:
            raise EvaluationError(f"{names[0]} and {name} were not run together "
                                  f"({'; '.join(changes[:3])}); evaluate them apart or run "
                                  "the campaign again")


def _planned(directory: Path) -> dict[str, dict]:
    path = directory / "campaign.json"
    if not path.exists():
        return {}
    return {c["condition"]: c for c in json.loads(path.read_text())["conditions"]}


def _read_conditions(found: list[Path], jobs: int):
    """``read_condition`` of each directory, in order; with ``jobs`` > 1 in that many
    processes (a condition's bags are read whole by one of them, so nothing read
    depends on how many)."""
    if jobs <= 1 or len(found) <= 1:
        return map(read_condition, found)
    with ProcessPoolExecutor(min(jobs, len(found))) as pool:
        return list(pool.map(read_condition, found))


def read_campaign(directory: Path, jobs: int = 1) -> list[Condition]:
    """Every condition of the campaign in ``directory``: those it recorded, and those it
    planned but has no bag of (status 'missing')."""
    plan = _planned(directory)
    found = sorted({p.parent for p in directory.glob("*/bag*") if any(p.glob("*.mcap"))})
    if not found and not plan:
        raise FileNotFoundError(f"no condition bags under {directory}")
    conditions, identities = {}, {}
    for condition_dir, (condition, identity) in zip(found, _read_conditions(found, jobs)):
        planned = plan.get(condition.name)
        if planned is not None:
            if planned["identity_digest"] != condition.identity_digest:
                raise EvaluationError(f"{condition_dir}: its bag was recorded by another run "
                                      "than campaign.json plans; run the campaign again")
            condition.planned = planned["planned_trials"]
            status = planned.get("status", "pending")
            condition.status = {"pending": "the campaign did not finish it",
                                "failed": f"failed: {planned.get('error')}"}.get(status, status)
        conditions[condition.name], identities[condition.name] = condition, identity
    if identities:
        _check_one_campaign(identities)
    for name, planned in plan.items():
        if name not in conditions:
            conditions[name] = Condition(name, planned["controller"], planned["noise"],
                                         planned["noise_mode"], planned["density"],
                                         planned["epsilon"], planned["identity_digest"], [],
                                         planned["planned_trials"], "missing: no bag")
    order = list(plan) + sorted(set(conditions) - set(plan))
    return [conditions[name] for name in order]


def evaluate(directory: Path, jobs: int = 1) -> dict:
    """Read every condition of ``directory`` and search the limits of its scenarios (in
    ``jobs`` processes); write the CSVs, figures and report."""
    from c130_bringup.analysis import report  # matplotlib is only needed here

    conditions = read_campaign(directory, jobs)
    _write_csv(directory / "trials.csv", TRIAL_COLUMNS,
               [_row(t) for c in conditions for t in c.trials])
    summaries = [summarize(c) for c in conditions]
    _write_csv(directory / "summary.csv", SUMMARY_COLUMNS, summaries)
    return report.write(directory, conditions, summaries, jobs)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="evaluate", description=helptext.summary(__doc__))
    parser.add_argument("directories", nargs="+", metavar="DIR", help="campaign directories")
    parser.add_argument("--jobs", type=_jobs, default=1, metavar="N",
                        help="read the conditions' bags and search the limits in N "
                             "processes (default 1; the files written are the same for "
                             "every N)")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    status = 0
    for directory in map(Path, args.directories):
        try:
            written = evaluate(directory, args.jobs)
        except (FileNotFoundError, EvaluationError) as err:
            print(f"evaluate: {err}", file=sys.stderr)
            status = 1
            continue
        print(f"evaluate: {directory}: {written['conditions']} conditions, {written['trials']} "
              f"trials; report: {written['report']}")
        if written["shortfalls"]:
            print(f"evaluate: {directory}: {len(written['shortfalls'])} conditions missing or "
                  "incomplete (listed at the top of the report)", file=sys.stderr)
            status = 1
    sys.exit(status)
