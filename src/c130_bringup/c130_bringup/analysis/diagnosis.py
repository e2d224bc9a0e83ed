"""The numbers of the section "Diagnosis": what the sensors can tell apart (from the
model), how each diagnoser (ours, or a user's: never pooled) did per true fault and noise
(the diagnostic competitions' detection, delay, isolation and false alarms), its
confusion, our diagnoser's threshold's trade-off, what each controller makes of each
diagnoser's word, and what it cost a step.

``report.diagnosis`` renders them; ``evaluation`` computes them for a campaign with a
diagnoser condition (``diagnosis: diagnoser``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from c130_bringup.analysis.labels import kinds_of
from c130_bringup.analysis.results import Evaluated, EvaluatedCondition, TrialRecord
from c130_bringup.analysis.trade_off import Curve
from c130_bringup.experiment.conditions import Diagnosis
from c130_fuel_sim import metrics
from c130_ftc_controllers import isolability

#: Who told the controllers, in the outcome table's column order.
TOLD_BY = (Diagnosis.NONE, Diagnosis.DIAGNOSER, Diagnosis.ORACLE)


@dataclass(frozen=True)
class Detection:
    """A diagnoser on the trials of one true fault (its kinds) at one noise level."""

    diagnoser: str
    """``EvaluatedCondition.diagnoser_label``."""
    kinds: str
    sigma: float
    trials: int
    detected: float | None
    """The share of trials with a fault named (None for fault-free trials)."""
    median_delay: float | None
    """Steps from the true onset to the first fault named (None: never named)."""
    delay_90: float | None
    isolated: float | None
    false_alarms: int


#: (diagnoser, sigma): a panel of the confusion.
Panel = tuple[str, float]


@dataclass
class Confusion:
    """True kinds (rows) against the last diagnosis's kinds (columns), per diagnoser and
    noise level."""

    truths: list[str]
    told: list[str]
    counts: dict[Panel, np.ndarray]
    shares: dict[Panel, np.ndarray]
    """Each row of ``counts`` over its sum."""


@dataclass(frozen=True)
class Outcome:
    """An arm's (by label) mean maximum imbalance [95% interval] told by one diagnoser,
    beside the same arm told nothing and told the truth, on the trials counted by all of
    them."""

    arm: str
    diagnoser: str
    sigma: float
    trials: int
    means: dict[Diagnosis, tuple[float, float, float]]
    """By ``TOLD_BY`` entry, for those run (``DIAGNOSER``: this diagnoser)."""
    ratio: float | None
    """The diagnoser's mean over the oracle's."""


@dataclass
class DiagnosisNumbers:
    """The numbers of the section "Diagnosis"."""

    isolability: list[tuple[str, dict[str, str], str]]
    """``isolability.by_kind``: what the model lets the sensors tell apart."""
    policies: list[str]
    detections: list[Detection]
    confusion: Confusion
    trade_off: dict[float, Curve]
    """Our diagnoser's, per noise level."""
    outcomes: list[Outcome]
    costs: dict[str, tuple[float, float] | None]
    """Per diagnoser, its mean decision ms and model evaluations a step over its
    conditions (None: it reports none)."""


#: (diagnoser, truth's kinds, sigma): a row of the diagnoser table.
Row = tuple[str, str, float]


def diagnosed_trials(pairs: list[Evaluated]) -> dict[Row, list[TrialRecord]]:
    """{(diagnoser, truth's kinds, sigma): trials} over the conditions a diagnoser told
    (ours or a user's: ``diagnosis: diagnoser``), the trials it told anything."""
    rows: dict[Row, list[TrialRecord]] = {}
    for condition, _ in pairs:
        if not condition.diagnosis.by_diagnoser:
            continue
        for trial in condition.trials:
            if trial.diagnosis:
                rows.setdefault((condition.diagnoser_label, kinds_of(trial.fault),
                                 condition.noise), []).append(trial)
    return rows


def _share(values: list[bool]) -> float | None:
    return float(np.mean(values)) if values else None


def _detection(diagnoser: str, kinds: str, sigma: float, trials: list[TrialRecord]
               ) -> Detection:
    told = [t.diagnosis for t in trials]
    delays = [d["detection_delay_steps"] for d in told if d["detection_delay_steps"] != ""]
    return Detection(
        diagnoser, kinds, sigma, len(trials),
        _share([d["detection_step"] != "" for d in told]) if kinds != "none" else None,
        float(np.median(delays)) if delays else None,
        float(np.percentile(delays, 90)) if delays else None,
        _share([d["isolated"] for d in told]), sum(d["false_alarm"] for d in told))


def confusion(rows: dict[Row, list[TrialRecord]]) -> Confusion:
    panels = sorted({(diagnoser, sigma) for diagnoser, _, sigma in rows})
    truths = sorted({kinds for _, kinds, _ in rows}, key=lambda k: (k != "none", k))
    told = sorted({kinds_of(t.diagnosed or "none") for trials in rows.values()
                   for t in trials}, key=lambda k: (k != "none", k))
    counts, shares = {}, {}
    for panel in panels:
        found = np.zeros((len(truths), len(told)))
        for (diagnoser, kinds, sigma), trials in rows.items():
            if (diagnoser, sigma) == panel:
                for t in trials:
                    found[truths.index(kinds), told.index(kinds_of(t.diagnosed or "none"))] += 1
        counts[panel] = found
        shares[panel] = found / np.maximum(found.sum(axis=1, keepdims=True), 1)
    return Confusion(truths, told, counts, shares)


def outcomes(pairs: list[Evaluated]) -> list[Outcome]:
    """Each arm's mean maximum imbalance told by each diagnoser, beside no diagnosis and
    the oracle, on the trials counted in all three (one refused, say, is left out of the
    others too)."""
    found: dict[tuple[str, float], dict[str, EvaluatedCondition]] = {}
    for condition, _ in pairs:
        if condition.noise_mode != "sensor" or condition.detection_delay \
                or condition.diagnosed_fault != -1:
            continue
        found.setdefault((condition.label, condition.noise), {}).setdefault(
            condition.diagnoser_label or condition.diagnosis, condition)
    rows = []
    for (label, sigma), told in sorted(found.items(), key=lambda item: (item[0][1], item[0][0])):
        for diagnoser in sorted(k for k in told if k not in TOLD_BY):
            arms = {Diagnosis.DIAGNOSER: told[diagnoser],
                    **{k: told[k] for k in (Diagnosis.NONE, Diagnosis.ORACLE) if k in told}}
            common = set.intersection(*({t.trial for t in c.counted()} for c in arms.values()))
            means = {name: metrics.mean_ci95([t.max_imbalance for t in arms[name].counted()
                                              if t.trial in common])
                     for name in TOLD_BY if name in arms}
            oracle = means.get(Diagnosis.ORACLE)
            ratio = (means[Diagnosis.DIAGNOSER][0] / oracle[0]
                     if oracle is not None and oracle[0] > 0 else None)
            rows.append(Outcome(label, diagnoser, sigma, len(common), means, ratio))
    return rows


def diagnosis(pairs: list[Evaluated], trade_off: dict[float, Curve]) -> DiagnosisNumbers | None:
    """The section's numbers (``trade_off``: ``trade_off.curve`` per noise level), or None
    when no trial was diagnosed by a diagnoser."""
    rows = diagnosed_trials(pairs)
    if not rows:
        return None
    costs: dict[str, list[tuple[float, float]]] = {}
    for c, r in pairs:
        if c.diagnosis.by_diagnoser:  # a user's diagnoser need not say what it spent
            spent = costs.setdefault(c.diagnoser_label, [])
            if r["diagnosis_ms"] != "":
                spent.append((r["diagnosis_ms"], r["diagnosis_evaluations"]))
    return DiagnosisNumbers(
        isolability.by_kind(isolability.table()), list(isolability.POLICIES),
        [_detection(*row, trials) for row, trials in
         sorted(rows.items(), key=lambda item: (item[0][0], item[0][2], item[0][1]))],
        confusion(rows), trade_off, outcomes(pairs),
        {name: (float(np.mean([ms for ms, _ in found])),
                float(np.mean([evaluations for _, evaluations in found]))) if found else None
         for name, found in sorted(costs.items())})
