"""What a campaign records of each trial it ran (``condition.json``'s ``trials``), read
from the trial's events the one way for both transports: the graph's trial client and the
in-process transport each hand the events they saw to ``TrialResult.ended`` or
``TrialResult.refused``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from c130_fuel_sim import protocol


@dataclass
class TrialResult:
    trial: int
    fault: str
    """The scenario, canonical."""
    seed: int
    steps: int
    outcome: str            # completed | failed
    reason: str
    missed_deadlines: int
    max_imbalance: float
    total_imbalance: float
    stranded_fuel: float
    restart_ms: float = float("nan")
    """Wall ms from asking for the trial to its start event (the first measurement follows
    it at once): what moving to a new trial costs (through DDS only)."""
    attempts: int = 1
    """How often the trial was started: more than once when a node died while it ran."""
    duration: float = float("nan")
    """Simulated seconds the trial ran (its substeps times ``plant_dt``)."""
    compute_s: float = float("nan")
    """CPU seconds of the trial's cores, the bag not included (in-process only: through
    DDS they run in other processes)."""

    @classmethod
    def ended(cls, ended: dict[str, str], **measured: Any) -> TrialResult:
        """The trial its end event's fields describe: failed when it did not complete or
        its commands may not all be its controller's (contested)."""
        reason = "" if ended["outcome"] == "completed" else ended["outcome"]
        if ended.get("contested"):
            reason = f"contested: {ended['contested']}"
        max_imbalance, total_imbalance, stranded_fuel = (
            float(ended.get(name, "nan")) for name in protocol.END_METRICS)
        return cls(int(ended["trial"]), str(protocol.scenario_of(ended)), int(ended["seed"]),
                   int(ended["steps"]), "failed" if reason else "completed", reason,
                   int(ended["missed_deadlines"]), max_imbalance, total_imbalance,
                   stranded_fuel, duration=float(ended.get("duration", "nan")), **measured)

    @classmethod
    def refused(cls, started: dict[str, str], refusal: str, **measured: Any) -> TrialResult:
        """The trial its start event's fields describe, which its controller refused: it
        answers none of its steps."""
        nan = float("nan")
        return cls(int(started["trial"]), str(protocol.scenario_of(started)),
                   int(started["seed"]), 0, "failed", f"controller refused: {refusal}", 0,
                   nan, nan, nan, **measured)
