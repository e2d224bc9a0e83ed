"""What the plant counts of the trial it runs, and the trial events that say it: the one
builder of /trial/events, used by the plant node and by the in-process transport alike, so
the two write the same fields in the same order (a campaign's in-process bag and its DDS
bag differ only in the wall-clock values: the response times).
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from . import faults, messages, metrics, protocol
from .fuel_system import NoiseSpec


@dataclass
class TrialAccount:
    run: str
    trial: int
    seed: int
    scenario: faults.Scenario
    scenario_id: int
    noise: NoiseSpec
    mode: str
    dt: float
    """The plant's substep (plant_dt)."""
    control_period: float = 1.0
    command_delay: float = 0.0
    compute_scale: float = 0.0
    author_named: bool = False
    """Whether the plant was told whose commands count (``command_author``)."""
    matched: int = 0
    """The most command writers matched while the trial ran."""
    steps: int = 0
    """Control periods taken (the last may be short)."""
    substeps: int = 0
    missed_deadlines: int = 0
    rejected_commands: int = 0
    foreign: Counter[str] = field(default_factory=Counter)
    """Commands refused while it ran, by writer (not the author's)."""
    authors: set[bytes] = field(default_factory=set)
    """The writers whose commands it took."""
    response_ms: list[float] = field(default_factory=list)
    """Wall ms from each answered step's measurement going out to its command coming in."""
    last_command_ns: int = -1
    """The stamp of the last command it took (-1: none). The trial's end names it, as ns
    after the trial's start (``last_command_after_ns``, so both transports write the same
    value): a recorder holds the trial whole only once that command's answers are in too
    (they come from other writers than the end, and may come after it)."""
    start_ns: int = -1
    """The stamp of the trial's start (its started event's)."""

    def contested(self) -> str:
        """Why the trial's commands may not be its controller's alone ('' if they are):
        they came from more than one writer, or, with no author named, more than one
        writer was matched while it ran."""
        if len(self.authors) > 1:
            return f"commands from {len(self.authors)} writers"
        if not self.author_named and self.matched > 1:
            return f"{self.matched} writers matched on {protocol.VALVE_CMD}"
        return ""

    def fields(self) -> dict:
        return {"run": self.run, "trial": self.trial, "seed": self.seed,
                **protocol.scenario_fields(self.scenario), "scenario_id": self.scenario_id,
                "noise_sigma": self.noise.sigma, "noise_mode": self.noise.mode,
                "mode": self.mode, "dt": self.dt, "control_period": self.control_period,
                "command_delay": self.command_delay, "compute_scale": self.compute_scale,
                "steps": self.steps, "substeps": self.substeps,
                "duration": repr(self.substeps * self.dt),
                "missed_deadlines": self.missed_deadlines,
                "rejected_commands": self.rejected_commands,
                "rejected_foreign": sum(self.foreign.values()),
                "foreign_writers": per_writer(self.foreign),
                "contested": self.contested(),
                "response_ms": " ".join(f"{ms:.4f}" for ms in self.response_ms)}

    def started(self, stamp_ns: int) -> messages.DiagnosticArray:
        self.start_ns = stamp_ns
        return self._event(stamp_ns, protocol.TRIAL_STARTED, {})

    def _last_command(self) -> dict:
        return {"last_command_after_ns": self.last_command_ns - self.start_ns
                if self.last_command_ns >= 0 else -1}

    def aborted(self, stamp_ns: int) -> messages.DiagnosticArray:
        """Its end before it completed (the next trial started first)."""
        return self._event(stamp_ns, protocol.TRIAL_ENDED, {
            "outcome": "aborted", **self._last_command()})

    def completed(self, stamp_ns: int, true_levels) -> messages.DiagnosticArray:
        """Its end, with the metrics of its true states at every substep (to the last bit:
        what a campaign reads without collecting every state)."""
        found = metrics.trial_metrics(np.asarray(true_levels), self.dt)
        return self._event(stamp_ns, protocol.TRIAL_ENDED, {
            "outcome": "completed", **self._last_command(),
            **{name: repr(found[name]) for name in protocol.END_METRICS}})

    def _event(self, stamp_ns: int, event: str, extra: dict) -> messages.DiagnosticArray:
        return messages.status_array(stamp_ns, protocol.TRIAL_STATUS, event,
                                     {**self.fields(), **extra})


def per_writer(counts: Counter) -> str:
    """``/rogue=12, /old_mpc=3``: refused commands by writer."""
    return ", ".join(f"{writer}={n}" for writer, n in sorted(counts.items()))
