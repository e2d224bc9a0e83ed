"""Cutting a bag into its trials, the one way the project does it: the evaluation, the
threshold trade-off and the tests read trials through ``recorded_trials``, and what a
diagnoser or an estimator was given through ``recorded_inputs``.

A trial that ran more than once (a node died while it ran, and the graph ran it again
under its number) is in the bag as often as it was started, the earlier starts cut
short: each trial is read as its latest start, with the end and the states stamped from
that start on.
"""
from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from c130_bringup.bags.reader import Bag
from c130_fuel_sim import model, protocol


@dataclass
class RecordedTrial:
    """One trial as its bag holds it. The plant's state messages name their trial in
    ``header.frame_id``; a decision belongs to the step whose stamp it carries."""

    number: int
    started: dict[str, str]
    ended: dict[str, str] | None = None
    """The end event's fields (None: the bag holds no end for this trial)."""
    ended_count: int = 0
    """How many end events the bag holds for its latest start (one, unless something went
    wrong)."""
    stamps: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    true_levels: np.ndarray = field(default_factory=lambda: np.empty((0, model.N_TANKS)))
    decisions: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))
    """One row per step but the last (action, decision ms, model evaluations); NaN where
    the bag holds no decision for that step."""
    controller_errors: list[str] = field(default_factory=list)
    """Why the controller refused this trial, if it did (its /diagnostics statuses)."""
    diagnoses: list[dict[str, str]] = field(default_factory=list)
    """The /fuel/diagnosis statuses of its scenario, in the order they were recorded (one
    from an oracle; a diagnoser may revise)."""
    attempts: int = 1
    """How often the bag saw it start (more than once: it ran again after a node died)."""
    applied: np.ndarray = field(default_factory=lambda: np.empty((0, 4)))
    """One row per command the plant recorded (/fuel/applied: ``APPLIED_CHANNELS``), in
    the order decided; none in a bag of an earlier version."""
    health_channels: tuple[str, ...] = ()
    """The channels of its faults' health (``faults.Scenario.health_channels``: ``leak T2
    F``, ...; none without a fault with a magnitude)."""
    health_stamps: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    """The measurements its health was published at (/fuel/health); none in a bag of an
    earlier version."""
    health: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    """(measurements, channels): the true effective magnitude of each fault at each of
    ``health_stamps``, the ground truth of wear."""
    prognoses: np.ndarray = field(default_factory=lambda: np.empty(
        (0, 1 + len(protocol.PROGNOSIS_CHANNELS))))
    """One row per /fuel/prognosis of its latest start, in time order: the time (s from
    its start) of the measurement it predicts from, then ``PROGNOSIS_CHANNELS``."""

    @property
    def scenario(self) -> str:
        """The trial's true scenario, canonical (a bag of an earlier version names the
        paper's fault number: its leak)."""
        return str(protocol.scenario_of(self.ended or self.started))

    @property
    def diagnosed(self) -> str:
        """The last diagnosis of its scenario, canonical ('' if the bag holds none)."""
        told = self.told()
        return str(told[-1][1]) if told else ""

    def told(self) -> list:
        """Its diagnoses as (decided step, or None for an oracle's; scenario); those that
        name no scenario (a user's diagnoser's mistake) are left out: ``malformed``."""
        found = []
        for values in self.diagnoses:
            try:
                found.append((protocol.decided_step(values),
                              protocol.scenario_of(values, "effective_step")))
            except ValueError:
                continue
        return found

    @property
    def malformed(self) -> int:
        """How many of its diagnoses named no scenario."""
        return len(self.diagnoses) - len(self.told())


TRIAL_TOPICS = (protocol.TRIAL_EVENTS, protocol.TRUE_LEVELS, protocol.DECISIONS,
                protocol.DIAGNOSTICS, protocol.DIAGNOSIS, protocol.APPLIED, protocol.HEALTH,
                protocol.PROGNOSIS)


def recorded_trials(bag: Bag) -> list[RecordedTrial]:
    """Every trial the bag saw start, in order, with what the bag holds of its latest
    start (the trial's events and states are told apart from an earlier start's by their
    stamps, which only grow in a graph's life)."""
    starts: dict[int, list[tuple[int, dict[str, str]]]] = {}
    ends: dict[tuple[str, int], list[tuple[int, dict[str, str]]]] = {}  # by (run, trial)
    levels: dict[int, dict[int, np.ndarray]] = {}
    health: dict[int, dict[int, tuple[tuple[str, ...], list[float]]]] = {}
    prognoses: dict[int, dict[int, np.ndarray]] = {}  # by trial number, then stamp
    decisions: dict[int, np.ndarray] = {}
    applied: dict[int, np.ndarray] = {}
    errors: dict[tuple[str, int], list[str]] = {}
    diagnoses: dict[int, list[dict[str, str]]] = {}
    for item in bag.messages(TRIAL_TOPICS):
        msg = item.message
        if item.topic in (protocol.TRUE_LEVELS, protocol.PROGNOSIS):
            named = protocol.trial_of(msg)
            if named is not None:
                state = item.topic == protocol.TRUE_LEVELS
                try:
                    channels = protocol.read_channels(
                        msg, model.TANKS if state else protocol.PROGNOSIS_CHANNELS)
                except ValueError:  # a user's prognoser's mistake: not a prognosis
                    continue
                (levels if state else prognoses).setdefault(named[1], {})[
                    protocol.stamp_ns(msg.header.stamp)] = channels
        elif item.topic == protocol.HEALTH:
            named = protocol.trial_of(msg)
            if named is not None:
                health.setdefault(named[1], {})[protocol.stamp_ns(msg.header.stamp)] = \
                    (tuple(msg.name), list(msg.position))
        elif item.topic == protocol.DECISIONS:
            # the first of a step's: a controller started later may answer the step again
            # from the plant's history, long after (the plant refuses that answer)
            decisions.setdefault(protocol.stamp_ns(msg.header.stamp),
                                 protocol.read_channels(msg, protocol.DECISION_CHANNELS))
        elif item.topic == protocol.APPLIED:
            applied[protocol.stamp_ns(msg.header.stamp)] = \
                protocol.read_channels(msg, protocol.APPLIED_CHANNELS)
        elif item.topic == protocol.DIAGNOSIS:
            values = protocol.find_status(msg, protocol.DIAGNOSIS_STATUS)
            if values is not None and "scenario_id" in values:
                scenario_id = int(values["scenario_id"])
                if values.get("decided_step") == str(protocol.TRIAL_START_VERDICT):
                    diagnoses[scenario_id] = []  # a trial's start: a rerun's are its own
                diagnoses.setdefault(scenario_id, []).append(values)
        elif item.topic == protocol.DIAGNOSTICS:
            values = protocol.find_status(msg, protocol.CONTROLLER_STATUS)
            if values is not None and "trial" in values:
                # by run too: a restarted controller may refuse an earlier run's trial
                said = errors.setdefault((values.get("run", ""), int(values["trial"])), [])
                if values[""] not in said:  # (and say it again, from the history)
                    said.append(values[""])
        else:
            values = protocol.find_status(msg, protocol.TRIAL_STATUS)
            if values is None:
                continue
            stamp = protocol.stamp_ns(msg.header.stamp)
            if values[""] == protocol.TRIAL_STARTED:
                starts.setdefault(int(values["trial"]), []).append((stamp, values))
            elif values[""] == protocol.TRIAL_ENDED:
                # by run too: a trial the plant ends only when the next run's first trial
                # starts (one its controller refused) has its end in the next run's bag
                ends.setdefault((values.get("run", ""), int(values["trial"])), []).append(
                    (stamp, values))
    trials = []
    for number in sorted(starts):
        start_ns, started = max(starts[number], key=lambda start: start[0])
        run = started.get("run", "")
        mine = [(stamp, values) for stamp, values in ends.get((run, number), ())
                if stamp >= start_ns]
        trial = RecordedTrial(number, started, mine[0][1] if mine else None, len(mine),
                              attempts=len(starts[number]))
        end_ns = mine[0][0] if mine else float("inf")
        series = {s: v for s, v in levels.get(number, {}).items() if start_ns <= s <= end_ns}
        trial.stamps = np.array(sorted(series), dtype=np.int64)
        trial.true_levels = np.array([series[s] for s in trial.stamps]).reshape(-1, model.N_TANKS)
        trial.decisions = np.array([decisions.get(int(s), np.full(3, np.nan))
                                    for s in trial.stamps[:-1]]).reshape(-1, 3)
        trial.applied = np.array([applied[s] for s in sorted(applied)
                                  if start_ns <= s <= end_ns]).reshape(-1, 4)
        told = {s: v for s, v in health.get(number, {}).items() if start_ns <= s <= end_ns}
        trial.health_stamps = np.array(sorted(told), dtype=np.int64)
        trial.health_channels = told[trial.health_stamps[0]][0] if told else ()
        trial.health = np.array([told[s][1] for s in trial.health_stamps],
                                dtype=float).reshape(len(told), len(trial.health_channels))
        predicted = {s: v for s, v in prognoses.get(number, {}).items()
                     if start_ns <= s <= end_ns}
        trial.prognoses = np.array([[(s - start_ns) / 1e9, *predicted[s]]
                                    for s in sorted(predicted)]).reshape(
            -1, 1 + len(protocol.PROGNOSIS_CHANNELS))
        trial.controller_errors = errors.get((run, number), [])
        trial.diagnoses = diagnoses.get(int(started.get("scenario_id", -1)), [])
        trials.append(trial)
    return trials


def recorded_inputs(bag: Bag) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Per trial number: what a diagnoser or an estimator is given, the measurements
    (/fuel/levels) and the valves the plant stepped with to reach each (/fuel/valves),
    in step order, (K + 1, 6) each, of the trial's latest start."""
    found: dict[int, dict[str, dict[int, list]]] = {}
    for item in bag.messages((protocol.LEVELS, protocol.VALVES)):
        named = protocol.trial_of(item.message)
        if named is None:
            continue
        slot = 0 if item.topic == protocol.LEVELS else 1
        names = model.TANKS if slot == 0 else model.VALVES
        # by frame too: a trial run again names its new start in its frames
        found.setdefault(named[1], {}).setdefault(item.message.header.frame_id, {}).setdefault(
            protocol.stamp_ns(item.message.header.stamp), [None, None])[slot] = \
            protocol.read_channels(item.message, names)
    inputs = {}
    for number, attempts in found.items():
        steps = max(attempts.values(), key=min)  # its latest start
        pairs = [steps[s] for s in sorted(steps) if all(x is not None for x in steps[s])]
        if pairs:
            inputs[number] = (np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs]))
    return inputs


def more_trials_bag(directory: Path, first: int) -> Path:
    """Where a condition's trials from ``first`` on are recorded: ``bag`` from 0, and
    ``bag_fromN`` for the trials from N on that a condition whose trials grew added."""
    return directory / ("bag" if first == 0 else f"bag_from{first}")


_TRIALS_BAG = re.compile(r"bag(?:_from(\d+))?")


def first_trial(bag: Path) -> int | None:
    """The first trial of a condition's bag, by its name (``more_trials_bag``); None for
    a directory that is none of its bags."""
    match = _TRIALS_BAG.fullmatch(bag.name)
    return int(match[1] or 0) if match else None


def condition_bags(directory: Path) -> list[Path]:
    """A condition's bags in the order of their trials: by name, ``bag_from10`` would
    come before ``bag_from4``, and a condition grown past ten trials would list its
    trials out of order (its means then differ in the last bits from a fresh run's).
    A bag of another name (one copied beside them) comes after them, by name: it is read,
    so a bag of another run is refused for its identity, not left out unseen (a bag being
    rewritten, ``bag.partial``, is no bag yet)."""
    found = {path: first_trial(path) for path in directory.glob("bag*")
             if path.is_dir() and path.suffix != ".partial"}
    return sorted(found, key=lambda path: (0, found[path], "") if found[path] is not None
                  else (1, 0, path.name))


def extent(bags: Iterable[Bag]) -> tuple[int, int]:
    """(the newest stamp of the bags' trials, the newest scenario id they ran): what a run
    that adds trials to them continues after (-1, -1 for bags with no trial)."""
    trials = [trial for bag in bags for trial in recorded_trials(bag)]
    last_ns = max((int(t.stamps.max()) for t in trials if len(t.stamps)), default=-1)
    last_id = max((int(t.started.get("scenario_id", -1)) for t in trials), default=-1)
    return last_ns, last_id
