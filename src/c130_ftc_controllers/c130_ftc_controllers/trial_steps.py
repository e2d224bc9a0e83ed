"""Following the plant's trial from its topics, with no ROS in it: each measurement paired
with the valves the plant applied in every substep since the measurement before it,
handed out in step order once all have arrived (and the trial's start event, which names
its dt and control period). Topics arrive in any order, so the nodes that work step by
step on the plant's output (the estimator, the diagnoser) see the sequence the in-process
harness sees.
"""
from __future__ import annotations

from collections.abc import Iterator
from typing import NamedTuple

import numpy as np

from c130_fuel_sim import messages, model, protocol
from c130_fuel_sim.parameters import Param

#: The parameter of a node that follows the trials step by step (estimator, diagnoser):
#: one that replaces a node that died ignores the trials its predecessor served, or that
#: run again (what the writers' histories give it again).
AFTER = Param("after_ns", -1, "read at start-up: ignore the trials started up to this "
              "stamp (ns), which the node this one replaces served (-1: none)",
              bounds=(-1, 2**62))


def substep_valves(valves) -> np.ndarray:
    """What the estimator and the diagnoser take as the valves that led to a measurement,
    as ``(substeps, 6)``: the valves applied in each substep since the measurement before
    it (model.md "Time": with a command delay they change within a period), or a single
    configuration ``(6,)``, applied in one substep (the paper's period, a substep each)."""
    return np.ascontiguousarray(np.asarray(valves, dtype=float).reshape(-1, model.N_TANKS))


class Ready(NamedTuple):
    """A measurement of the current trial with what led to it."""

    step: int
    msg: messages.JointState
    """The measurement message (its stamp and frame are the answer's)."""
    measured: np.ndarray
    valves: np.ndarray
    """(substeps, 6): the valves of each substep since the measurement before it (none
    for the trial's first), from /fuel/valves, which the plant stamps at each substep's
    end."""


class TrialSteps:
    def __init__(self, after_ns: int = -1):
        """``after_ns``: trials started up to this stamp are not followed."""
        self.after_ns = after_ns
        self.trial: protocol.StartedTrial | None = None
        # by stamp, waiting for their turn: the measurements (message, levels), the valves
        self.measurements: dict[int, tuple[messages.JointState, np.ndarray]] = {}
        self.valves: dict[int, np.ndarray] = {}
        self.last_ns = -1

    def start(self, values: dict[str, str], stamp_ns: int) -> bool:
        """A trial-started event's key-values; True if it starts a newer trial (trials
        are ordered by stamp: numbers start again with each run)."""
        if stamp_ns <= self.after_ns or (self.trial is not None
                                         and stamp_ns <= self.trial.start_ns):
            return False
        self.trial = protocol.StartedTrial.of_event(values, stamp_ns)
        return True

    def add_measurement(self, msg: messages.JointState) -> None:
        """A plant state message (the trial's frame names it, its channels the tanks;
        ValueError if not). One refused here is never handed out: the next one's valves
        go back to the measurement before it."""
        if protocol.trial_of(msg) is None:
            raise ValueError("it names no trial")
        self.measurements[protocol.stamp_ns(msg.header.stamp)] = (
            msg, protocol.read_channels(msg, model.TANKS))

    def add_valves(self, msg: messages.JointState) -> None:
        """A /fuel/valves message (ValueError if its channels are wrong)."""
        self.valves[protocol.stamp_ns(msg.header.stamp)] = protocol.read_channels(
            msg, model.VALVES)

    def ready(self, may_take=lambda step: True) -> Iterator[Ready]:
        """The measurements of the current trial, in stamp order, as long as the valves
        of the substep each ends have come (those of the substeps before it come first,
        in order, on one topic) and ``may_take(step)``; earlier trials' are dropped."""
        if self.trial is None:
            return
        trial = self.trial
        for stamp in sorted(self.measurements):
            msg, measured = self.measurements[stamp]
            if stamp < trial.start_ns or stamp <= self.last_ns:
                del self.measurements[stamp]  # an earlier trial's
                continue
            if protocol.trial_of(msg) != trial.named or stamp not in self.valves \
                    or not protocol.is_of_start(msg, trial.start_ns):
                break  # the next trial's (it waits for its start event), or no valves yet
            step = trial.step_index(stamp)
            if not may_take(step):
                break
            del self.measurements[stamp]
            since = max(self.last_ns, trial.start_ns)
            window = sorted(s for s in self.valves if since < s <= stamp)
            self.last_ns = stamp
            yield Ready(step, msg, measured,
                        np.array([self.valves[s] for s in window]).reshape(-1, model.N_TANKS))
        self.valves = {s: v for s, v in self.valves.items() if s > self.last_ns}
