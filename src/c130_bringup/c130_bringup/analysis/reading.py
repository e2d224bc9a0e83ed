"""A campaign directory's bags read into ``EvaluatedCondition`` records: the condition
from each bag's own metadata, the trials from /trial/events, the metrics from the true
levels, the cost of each decision from /controller/decisions (a node of the user's, which
reports none: its policy from the commands the plant applied). What the campaign plans
(``campaign.json``) and how its graph saw each trial (``condition.json``) say what is
missing, which condition directories are an earlier config's (left out), and why a trial
is left out.

It refuses to put together what was not run together (``EvaluationError``). The one
module of ``analysis`` that opens a campaign's bags for their trials (``trade_off``
reads their measurements again); ``evaluate`` calls it.
"""
from __future__ import annotations

import json
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from c130_bringup.analysis.results import EvaluatedCondition, TrialRecord
from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import (
    RecordedTrial,
    condition_bags,
    recorded_inputs,
    recorded_trials,
)
from c130_bringup.experiment.conditions import Condition, Diagnosis
from c130_bringup.experiment.identity import identity_changes
from c130_fuel_sim import metrics, model, prognostics, protocol
from c130_fuel_sim.scenarios import diagnosis_rule

#: The identity fields every condition of one report must share.
CAMPAIGN_FIELDS = ("seed", "faults", "fault_draw", "transport", "version")
#: What a bag's condition record holds of every condition; the rest of it is the further
#: controller parameters the campaign set.
CONDITION_KEYS = frozenset(Condition(0, "none").describe()) | {"identity", "identity_digest",
                                                                "diagnosis_wait"}


class EvaluationError(ValueError):
    """Bags that cannot be evaluated together, or at all; the message says which."""


def _number(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def _graph_failures(condition_dir: Path) -> dict[int, str]:
    """Trials the campaign's graph failed (a controller that died, say), by number."""
    marker = condition_dir / "condition.json"
    if not marker.exists():
        return {}
    return {t["trial"]: t["reason"] for t in json.loads(marker.read_text())["trials"]
            if t["outcome"] != "completed"}


def exclusion(recorded: RecordedTrial, graph_reason: str = "") -> tuple[str, str]:
    """(outcome, why the summary leaves the trial out, or '')."""
    outcome = "no_end_event" if recorded.ended is None else recorded.ended["outcome"]
    ended = recorded.ended or {}
    reasons = []
    contested = ended.get("contested", "")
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
        if len(recorded.true_levels) != int(ended.get("substeps", ended["steps"])) + 1:
            reasons.append("incomplete record")
        if int(ended["missed_deadlines"]):
            reasons.append("missed deadlines")
    return outcome, "; ".join(dict.fromkeys(reasons))


def _info(bag: Bag, bag_dir: Path) -> dict[str, Any]:
    list(bag.raw_messages([]))  # the metadata records are read with the file
    info = bag.metadata.get("c130_condition", {})
    if not info:
        raise EvaluationError(f"{bag_dir}: the bag does not say which condition it recorded")
    if "identity" not in info:
        raise EvaluationError(f"{bag_dir}: the bag records no identity (it was made by an "
                              "older version); run its campaign again")
    return info


def _diagnosis_of(info: dict[str, Any], condition_dir: Path) -> Diagnosis:
    """Who told the condition's controllers the fault (a bag of an earlier version, which
    records none: the oracle)."""
    try:
        return Diagnosis(info.get("diagnosis", Diagnosis.ORACLE))
    except ValueError:
        raise EvaluationError(f"{condition_dir}: its bag records the diagnosis "
                              f"{info['diagnosis']!r}, none of {', '.join(Diagnosis)}") from None


def read_condition(condition_dir: Path) -> tuple[EvaluatedCondition, dict[str, Any]]:
    """A condition and its trials from its bags, with its identity. Several bags of one
    condition are read as one only if their identities agree."""
    bags = [p for p in condition_bags(condition_dir) if any(p.glob("*.mcap"))]
    opened = [(path, Bag(path)) for path in bags]
    infos = [_info(bag, path) for path, bag in opened]
    digests = {info["identity_digest"] for info in infos}
    if len(digests) > 1:
        changes = identity_changes(json.loads(infos[0]["identity"]),
                                   json.loads(infos[-1]["identity"]))
        raise EvaluationError(f"{condition_dir}: its bags were recorded by different runs "
                              f"({'; '.join(changes[:3])}); they cannot make one row")
    info: dict[str, Any] = {k: _number(v) for k, v in infos[0].items()}
    condition = EvaluatedCondition(
        info["condition"], info["controller"], float(info["noise"]), info["noise_mode"],
        float(info["density"]), info.get("epsilon", ""), infos[0]["identity_digest"], [],
        estimator=info.get("estimator", "none"),
        horizon=int(info["horizon"]) if info.get("horizon", "") != "" else "",
        diagnosis=_diagnosis_of(info, condition_dir),
        detection_delay=int(info.get("detection_delay", 0)),
        diagnosed_fault=diagnosis_rule(infos[0].get("diagnosed_fault", "-1")),
        dt=float(info.get("dt", 1.0)),
        control_period=float(info.get("control_period", info.get("dt", 1.0))),
        command_delay=float(info.get("command_delay", 0.0)),
        compute_scale=float(info.get("compute_scale", 0.0)),
        rate=float(info.get("rate", 0.0)), command=infos[0].get("command", ""),
        diagnoser_command=infos[0].get("diagnoser_command", ""),
        diagnosis_wait=infos[0].get("diagnosis_wait") == "True",
        prognoser=infos[0].get("prognoser", "none"),
        prognoser_command=infos[0].get("prognoser_command", ""),
        parameters=tuple(sorted((k, v) for k, v in info.items() if k not in CONDITION_KEYS)))
    failures = _graph_failures(condition_dir)
    for _, bag in opened:
        applied = _applied_commands(bag) if condition.external else {}
        for recorded in recorded_trials(bag):
            condition.trials.append(_trial(condition, recorded,
                                           failures.get(recorded.number, ""),
                                           applied.get(recorded.number)))
    return condition, json.loads(infos[0]["identity"])


def _applied_commands(bag: Bag) -> dict[int, np.ndarray]:
    """Per trial, the action the plant applied at each step (/fuel/valves, which the
    plant publishes with each state: the valves it stepped with to reach it): the policy
    of a node of the user's, which reports no decisions of its own."""
    return {number: model.action_index(valves[1:])
            for number, (_, valves) in recorded_inputs(bag).items()}


def _nan_or(values: np.ndarray, reduce: Any) -> float:
    return float(reduce(values)) if len(values) else float("nan")


def _trial(condition: EvaluatedCondition, recorded: RecordedTrial, graph_reason: str,
           applied: np.ndarray | None = None) -> TrialRecord:
    """The trial's record; ``applied``: the actions the plant applied, which stand for
    the decisions of a controller that reports none."""
    outcome, excluded = exclusion(recorded, graph_reason)
    fields = recorded.ended or recorded.started
    series = metrics.imbalance_series(recorded.true_levels)
    plant_dt = float(fields.get("dt", 1.0))  # the true levels are every substep's
    delays = recorded.applied[:, 2] - recorded.applied[:, 0]
    delays = delays[~np.isnan(delays)]
    spent = recorded.decisions[~np.isnan(recorded.decisions).any(axis=1)]
    responses = np.array([float(ms) for ms in fields.get("response_ms", "").split()])
    return TrialRecord(
        condition.name, condition.controller, condition.noise, condition.noise_mode,
        condition.density, condition.epsilon, recorded.number, int(fields["seed"]),
        recorded.scenario, recorded.diagnosed, int(fields["steps"]),
        _nan_or(series, metrics.max_imbalance),
        _nan_or(series, lambda found: metrics.total_imbalance(found, plant_dt)),
        metrics.stranded_fuel(recorded.true_levels), int(fields["missed_deadlines"]),
        _nan_or(spent[:, 1], np.mean), _nan_or(spent[:, 2], np.mean),
        _nan_or(responses, np.mean), _nan_or(responses, np.max),
        outcome, _diagnosis(recorded, (len(series) - 1) * plant_dt if len(series) else None),
        excluded, series,
        spent[:, 0].astype(int) if applied is None else applied,
        (len(series) - 1) * plant_dt if len(series) else float("nan"),
        _nan_or(delays, np.mean), _nan_or(delays, np.max), _nan_or(spent[:, 2], np.max),
        _prognosis(recorded, (len(series) - 1) * plant_dt))


def _prognosis(recorded: RecordedTrial, end_time: float) -> dict[str, Any]:
    """The metrics of the trial's end-time predictions against its own end, and of its
    threshold-crossing predictions against the true scenario's crossing (model.md's
    threshold; the same metrics, ``crossing_`` before their names, NaN where the trial
    crossed none or no prediction came before it: a fault that strikes at once has
    crossed at its onset). Empty: nobody predicted, or the trial did not end in the bag."""
    if not len(recorded.prognoses) or recorded.ended is None:
        return {}
    channel = {name: 1 + i for i, name in enumerate(protocol.PROGNOSIS_CHANNELS)}
    times, rows = recorded.prognoses[:, 0], recorded.prognoses
    found: dict[str, Any] = prognostics.prognosis_metrics(
        times, rows[:, channel["end_time"]], end_time)
    fields = recorded.ended
    dt = float(fields.get("dt", 1.0))
    crossed = prognostics.crossing_time(protocol.scenario_of(fields), end_time, dt,
                                        float(fields.get("control_period", dt)))
    found["crossing_time"] = crossed
    found |= {f"crossing_{name}": value for name, value in prognostics.prognosis_metrics(
        times, rows[:, channel["threshold_time"]], crossed).items()}
    spent = rows[:, channel["decision_ms"]]
    found["prognosis_ms"] = _nan_or(spent[~np.isnan(spent)], np.mean)  # (a user's: NaN)
    return found


def _diagnosis(recorded: RecordedTrial, end_time: float | None) -> dict[str, Any]:
    """The trial's diagnosis metrics (its magnitudes as they are at ``end_time``), and what
    a diagnoser's decisions cost a step."""
    fields = recorded.ended or recorded.started
    dt = float(fields.get("dt", 1.0))
    found = metrics.diagnosis_metrics(protocol.scenario_of(fields), recorded.told(),
                                      float(fields.get("control_period", dt)), end_time)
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


def _check_one_campaign(identities: dict[str, dict[str, Any]]) -> None:
    """Conditions of one report must come from one campaign: same seeds, faults, code."""
    names = list(identities)
    first = {k: identities[names[0]].get(k) for k in CAMPAIGN_FIELDS}
    for name in names[1:]:
        changes = identity_changes(first, {k: identities[name].get(k) for k in CAMPAIGN_FIELDS})
        if changes:
            raise EvaluationError(f"{names[0]} and {name} were not run together "
                                  f"({'; '.join(changes[:3])}); evaluate them apart or run "
                                  "the campaign again")


def _planned(directory: Path) -> dict[str, dict[str, Any]]:
    path = directory / "campaign.json"
    if not path.exists():
        return {}
    return {c["condition"]: c for c in json.loads(path.read_text())["conditions"]}


def _read_conditions(found: list[Path], jobs: int) -> Iterable[
        tuple[EvaluatedCondition, dict[str, Any]]]:
    """``read_condition`` of each directory, in order; with ``jobs`` > 1 in that many
    processes (a condition's bags are read whole by one of them, so nothing read
    depends on how many)."""
    if jobs <= 1 or len(found) <= 1:
        return map(read_condition, found)
    with ProcessPoolExecutor(min(jobs, len(found))) as pool:
        return list(pool.map(read_condition, found))


def _as_planned(condition: EvaluatedCondition, planned: dict[str, Any],
                condition_dir: Path) -> None:
    """What ``campaign.json`` says of a recorded condition: its planned trials and status."""
    if planned["identity_digest"] != condition.identity_digest:
        raise EvaluationError(f"{condition_dir}: its bag was recorded by another run "
                              "than campaign.json plans; run the campaign again")
    condition.planned = planned["planned_trials"]
    status = planned.get("status", "pending")
    condition.status = {"pending": "the campaign did not finish it",
                        "failed": f"failed: {planned.get('error')}"}.get(status, status)


def read_campaign(directory: Path, jobs: int = 1) -> tuple[list[EvaluatedCondition], list[str]]:
    """Every condition of the campaign in ``directory``: those it recorded, and those it
    planned but has no bag of (status 'missing'), in the plan's order; with the names of
    the condition directories it does not plan (left by an earlier config), which are
    not read. Without a plan (no ``campaign.json``), every condition with a bag, by
    name."""
    plan = _planned(directory)
    recorded = sorted({p.parent for p in directory.glob("*/bag*") if any(p.glob("*.mcap"))})
    if not recorded and not plan:
        raise FileNotFoundError(f"no condition bags under {directory}")
    found = [d for d in recorded if not plan or d.name in plan]
    conditions, identities = {}, {}
    for condition_dir, (condition, identity) in zip(found, _read_conditions(found, jobs)):
        if condition.name in plan:
            _as_planned(condition, plan[condition.name], condition_dir)
        conditions[condition.name], identities[condition.name] = condition, identity
    if identities:
        _check_one_campaign(identities)
    for name, planned in plan.items():
        if name not in conditions:
            conditions[name] = EvaluatedCondition(
                name, planned["controller"], planned["noise"], planned["noise_mode"],
                planned["density"], planned["epsilon"], planned["identity_digest"], [],
                planned["planned_trials"], "missing: no bag")
    order = list(plan) or sorted(conditions)
    return [conditions[name] for name in order], [d.name for d in recorded if d not in found]
