"""What an evaluated campaign is made of: conditions and their trials as read from the
bags, shared by ``evaluate`` (which reads and summarises them) and ``report`` (which
draws and tabulates them)."""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from c130_ftc_controllers import registry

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
    diagnosis: dict
    """``metrics.diagnosis_metrics`` of its diagnoses, and a diagnoser's mean cost a step
    (``diagnosis_ms``, ``diagnosis_evaluations``; '' for an oracle)."""
    excluded: str
    """Why the summary leaves this trial out ('' when it is counted)."""
    imbalance: np.ndarray = field(repr=False, default=None)
    actions: np.ndarray = field(repr=False, default=None)

    @property
    def counted(self) -> bool:
        return not self.excluded


@dataclass
class Condition:
    name: str
    controller: str
    noise: float
    noise_mode: str
    density: float
    epsilon: float | str
    identity_digest: str
    trials: list[Trial]
    planned: int | None = None
    """Trials the campaign planned for it (None when no campaign.json says)."""
    status: str = "complete"
    """The campaign's word on it: complete, failed (with why), or missing."""
    estimator: str = "none"
    horizon: int | str = ""
    """MPC's N ('' for the other controllers)."""
    diagnosis: str = "oracle"
    """Who told the controllers the fault (``experiment.DIAGNOSES``)."""
    detection_delay: int = 0
    diagnosed_fault: int | str = -1
    """``scenarios.diagnosis_rule``: -1 the truth, -2 the neighbour's, ``nominal``, or a
    scenario."""

    @property
    def paper_setting(self) -> bool:
        """The paper's assumptions: raw measurements and a correct, timely diagnosis."""
        return self.estimator == "none" and not self.detection_delay \
            and self.diagnosed_fault == -1 and self.diagnosis == "oracle"

    @property
    def default_parameters(self) -> bool:
        """Every parameter but the noise at its default (the paper's Table 1 value)."""
        try:
            defaults = registry.defaults(self.controller)
        except registry.UnknownController:  # a node of the user's, or a plugin not here
            return False
        density = defaults.get("density", 1.0)
        epsilon = defaults.get("epsilon", "")
        return self.density == density and (self.epsilon == "" or self.epsilon == epsilon)

    def family(self) -> str:
        """'table1' when every parameter but the noise is the paper's Table 1 value, in
        the paper's setting."""
        return "table1" if self.paper_setting and self.default_parameters else "other"

    def counted(self) -> list[Trial]:
        return [t for t in self.trials if t.counted]

    def exclusions(self) -> Counter:
        return Counter(t.excluded for t in self.trials if not t.counted)

    def shortfall(self) -> str:
        """'' when every planned trial is in the bag and the campaign completed it; else
        what is missing, for the top of the report."""
        problems = [] if self.status == "complete" else [self.status]
        if self.planned is not None and len(self.trials) < self.planned:
            problems.append(f"{len(self.trials)} of {self.planned} planned trials recorded")
        return "; ".join(problems)


def action_counts(condition: Condition) -> Counter:
    return Counter(int(a) for t in condition.counted() for a in t.actions)
