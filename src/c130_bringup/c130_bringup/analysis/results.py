"""What an evaluated campaign is made of: each condition as its bags recorded it
(``EvaluatedCondition``, with its trials as ``TrialRecord``), and what a summary row is.

Records and the questions they answer about themselves (which trials count, why the others
are left out), nothing that reads a file: ``reading`` makes them from the bags. Every
other module of ``analysis`` reads them; they import nothing of c130_bringup but
``labels`` and ``experiment.conditions`` (its ``Diagnosis``). The condition a campaign
plans is ``experiment.conditions.Condition``; this is the one its bags say was run.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from c130_bringup.analysis.labels import (
    command_name,
    controller_label,
    fault_class,
    told_words,
)
from c130_bringup.experiment.conditions import Diagnosis
from c130_ftc_controllers import registry

#: A row of summary.csv: ``summary.summarize`` of a condition, by column name.
Summary = dict[str, Any]
#: How a label names the parameters that are not their own words.
SETTING_NAMES = {"density": "rho", "control_period": "period", "command_delay": "delay",
                 "compute_scale": "compute", "rate": "realtime"}


@dataclass
class TrialRecord:
    """One trial of a condition, evaluated: its row of trials.csv, and the series the
    figures draw."""

    condition: str
    controller: str
    noise: float
    noise_mode: str
    density: float
    epsilon: float | str
    trial: int
    seed: int
    fault: str
    """The true scenario, canonical."""
    diagnosed: str
    """What the controller was last told of it, canonical ('' if the bag holds nothing)."""
    steps: int
    max_imbalance: float
    total_imbalance: float
    stranded_fuel: float
    missed_deadlines: int
    mean_decision_ms: float
    """The controller's own account (/controller/decisions), NaN if it gives none."""
    evaluations_per_step: float
    mean_response_ms: float
    """The plant's account, for every controller: measurement out to command in."""
    max_response_ms: float
    outcome: str
    """completed, aborted or no_end_event: how the trial ended in the bag."""
    diagnosis: dict[str, Any]
    """``metrics.diagnosis_metrics`` of its diagnoses, and a diagnoser's mean cost a step
    (``diagnosis_ms``, ``diagnosis_evaluations``; '' for an oracle)."""
    excluded: str
    """Why the summary leaves this trial out ('' when it is counted)."""
    imbalance: np.ndarray = field(repr=False)
    """D at every step, the initial state included."""
    actions: np.ndarray = field(repr=False)
    """The action of every step that has a decision; for a node of the user's, which
    reports none, the command the plant applied at every step (/fuel/valves)."""
    duration: float = float("nan")
    """The trial's end time (model.md's metrics in time)."""
    mean_applied_delay: float = float("nan")
    """Mean time from a measurement to when the command answering it applied (the command
    delay and any charged compute, as the plant recorded them; NaN: none recorded)."""
    max_applied_delay: float = float("nan")
    max_decision_evaluations: float = float("nan")
    """The most model evaluations any decision of the trial spent."""
    prognosis: dict[str, Any] = field(default_factory=dict)
    """``prognostics.prognosis_metrics`` of its end-time predictions (at every lambda),
    the same of its threshold-crossing predictions (``crossing_...``, with the true
    ``crossing_time``), and the prognoser's mean wall ms a prediction
    (``prognosis_ms``); empty when nobody predicted."""

    @property
    def counted(self) -> bool:
        return not self.excluded


@dataclass(frozen=True)
class LeftOut:
    """Trials of one condition left out for one reason (the trial's own scenario taken
    out of it, so that one refusal of many scenarios reads as one)."""

    reason: str
    classes: tuple[str, ...]
    """The fault classes (``labels.fault_class``) of those trials, in name order."""
    trials: int


@dataclass
class EvaluatedCondition:
    """A condition as its bags recorded it, with every trial they saw start."""

    name: str
    controller: str
    noise: float
    noise_mode: str
    density: float
    epsilon: float | str
    identity_digest: str
    trials: list[TrialRecord]
    planned: int | None = None
    """Trials the campaign planned for it (None when no campaign.json says)."""
    status: str = "complete"
    """The campaign's word on it: complete, failed (with why), or missing."""
    estimator: str = "none"
    horizon: int | str = ""
    """MPC's N ('' for the other controllers)."""
    diagnosis: Diagnosis = Diagnosis.ORACLE
    """Who told the controllers the fault."""
    detection_delay: int = 0
    diagnosed_fault: int | str = -1
    """``scenarios.diagnosis_rule``: -1 the truth, -2 the neighbour's, ``nominal``, or a
    scenario."""
    dt: float = 1.0
    control_period: float = 0.0
    """Simulated seconds between measurements; 0 (taken as ``dt``, one substep a period)
    only where it is built by hand."""
    command_delay: float = 0.0
    compute_scale: float = 0.0
    rate: float = 0.0
    """Realtime at this many simulated seconds a wall second; 0: lockstep."""
    command: str = ""
    """The command that started a node of the user's as the controller ('' for one of
    ours): ``controller`` is then the label the campaign gave it."""
    diagnoser_command: str = ""
    """The command that started a diagnoser of the user's ('' for ours, or none)."""
    diagnosis_wait: bool = False
    """Its controller waited for the diagnoser's verdict on each measurement (a bag
    recorded without the key did not)."""
    prognoser: str = "none"
    """Who predicted each trial's end (issue 31): ``none``, ``ours`` or ``user``; a bag
    recorded without a prognoser's keys had none."""
    prognoser_command: str = ""
    """The command that started a prognoser of the user's ('' for ours, or none)."""
    parameters: tuple[tuple[str, Any], ...] = ()
    """The further controller parameters the campaign set, by their ROS names."""

    @property
    def external(self) -> bool:
        """Its controller is a node of the user's, which takes none of our parameters."""
        return bool(self.command)

    def __post_init__(self) -> None:
        self.control_period = self.control_period or self.dt

    def _defaults(self) -> dict[str, Any] | None:
        """The controller's parameter defaults ({} for a node of the user's; None for a
        plugin not installed here)."""
        if self.external:
            return {}
        try:
            return registry.defaults(self.controller)
        except registry.UnknownController:
            return None

    def changed(self) -> dict[str, Any]:
        """Its parameters off their defaults (the noise apart), by name: MPC's horizon,
        the density, epsilon, the step, the time (a control period other than the step,
        a command delay, charged compute, realtime), further ones (for a plugin not
        installed here, every further one it was given). One its bag does not record ('')
        is taken as its default."""
        defaults = {"density": 1.0, "dt": 1.0} | (self._defaults() or {}) | {
            "control_period": self.dt, "command_delay": 0.0, "compute_scale": 0.0, "rate": 0.0}
        values = {"horizon": self.horizon, "density": self.density, "epsilon": self.epsilon,
                  "dt": self.dt, "control_period": self.control_period,
                  "command_delay": self.command_delay, "compute_scale": self.compute_scale,
                  "rate": self.rate, **dict(self.parameters)}
        return {name: value for name, value in values.items() if value != "" and value !=
                defaults.get(name, "") and str(value) != str(defaults.get(name, ""))}

    @property
    def arm_label(self) -> str:
        """What acts on the measurements, as the report names it: the controller (a node
        of the user's by its label), MPC's horizon where it is not the paper's, the
        estimator."""
        horizon = self.changed().get("horizon", "")
        label = controller_label(self.controller) + (f" N={horizon}" if horizon != "" else "")
        return label + (" + estimator" if self.estimator != "none" else "")

    @property
    def label(self) -> str:
        """The condition but for its noise and its diagnosis: ``arm_label`` and every
        other parameter off its default (``online RL, rho=0.2, epsilon=0.2``)."""
        return self.label_apart()

    def label_apart(self, *names: str) -> str:
        """``label`` without the parameters ``names``: what a sweep over them holds."""
        rest = [f"{SETTING_NAMES.get(name, name)}={value:g}" if isinstance(value, float)
                else f"{SETTING_NAMES.get(name, name)}={value}"
                for name, value in self.changed().items()
                if name != "horizon" and name not in names]
        return ", ".join([self.arm_label, *rest])

    @property
    def diagnoser_label(self) -> str:
        """Which diagnoser told its controller ('' where none did): ours, or the user's
        by the program its command runs; and whether the controller waited for it."""
        if not self.diagnosis.by_diagnoser:
            return ""
        who = (f"diagnoser {command_name(self.diagnoser_command)}" if self.diagnoser_command
               else "our diagnoser")
        return f"{who}, waited for" if self.diagnosis_wait else who

    @property
    def told(self) -> str:
        """Who told its controller the fault, and what, where that is not the oracle's
        truth on time ('' where it is)."""
        who = self.diagnoser_label or ("no diagnosis" if self.diagnosis is Diagnosis.NONE
                                       else "")
        return ", ".join(filter(None, [who, told_words(self.detection_delay,
                                                        self.diagnosed_fault)]))

    @property
    def full_label(self) -> str:
        """Everything but the noise that tells the condition apart: ``label`` and
        ``told``."""
        return ", ".join(filter(None, [self.label, self.told]))

    @property
    def paper_setting(self) -> bool:
        """The paper's assumptions: raw measurements and a correct, timely diagnosis."""
        return self.estimator == "none" and not self.detection_delay \
            and self.diagnosed_fault == -1 and self.diagnosis is Diagnosis.ORACLE

    @property
    def default_parameters(self) -> bool:
        """Every parameter but the noise at its default (the paper's Table 1 value; a
        node of the user's takes none of ours)."""
        return self._defaults() is not None and not self.changed()

    def family(self) -> str:
        """'table1' when every parameter but the noise is the paper's Table 1 value, in
        the paper's setting."""
        return "table1" if self.paper_setting and self.default_parameters else "other"

    def counted(self) -> list[TrialRecord]:
        return [t for t in self.trials if t.counted]

    def exclusions(self) -> Counter[str]:
        """Trials left out by their exclusion, word for word (summary.csv's reasons)."""
        return Counter(t.excluded for t in self.trials if not t.counted)

    def left_out(self) -> list[LeftOut]:
        """The trials left out, one entry per reason once each trial's own scenario is
        taken out of it (a controller that refuses five fault classes gives one reason
        with five classes, not five reasons), in the order of the reasons."""
        grouped: dict[str, list[TrialRecord]] = {}
        for trial in self.trials:
            if not trial.counted:
                reason = trial.excluded.replace(f"'{trial.fault}'", "the trial's fault")
                grouped.setdefault(reason, []).append(trial)
        return [LeftOut(reason, tuple(sorted({fault_class(t.fault) for t in trials})),
                        len(trials)) for reason, trials in sorted(grouped.items())]

    def shortfall(self) -> str:
        """'' when every planned trial is in the bag and the campaign completed it; else
        what is missing, for the top of the report."""
        problems = [] if self.status == "complete" else [self.status]
        if self.planned is not None and len(self.trials) < self.planned:
            problems.append(f"{len(self.trials)} of {self.planned} planned trials recorded")
        return "; ".join(problems)


#: A condition with its summary row: what every section of the report selects from.
Evaluated = tuple[EvaluatedCondition, Summary]
