"""The topic contract without ROS: topic, channel and status names, the readers of
messages and the builders of the announcements. Readers here take any object with the
message's fields (an rclpy message, or a ``messages`` record decoded from a bag), and the
builders make ``messages`` records, so the evaluation of recorded runs and the in-process
transport need no ROS installation. ``contract`` adds the QoS profiles and turns these
records into rclpy messages for the nodes.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import faults, fuel_system, messages

if TYPE_CHECKING:
    from .plant import Applied

LEVELS = "/fuel/levels"
TRUE_LEVELS = "/fuel/true_levels"
VALVES = "/fuel/valves"
IMBALANCE = "/fuel/imbalance"
VALVE_CMD = "/fuel/valve_cmd"
DECISIONS = "/controller/decisions"
CLOCK = "/clock"
TRIAL_EVENTS = "/trial/events"
DIAGNOSTICS = "/diagnostics"
LEAK = "/fuel/leak"
DIAGNOSIS = "/fuel/diagnosis"
#: The estimator node's estimate of each measurement (same stamp, trial frame and channels).
ESTIMATED_LEVELS = "/fuel/estimated_levels"
#: When each command applied (model.md's command delay and charged compute): the plant's
#: record, stamped like the command (the measurement it answers) with its trial frame.
APPLIED = "/fuel/applied"
#: The true effective magnitude of each fault at every measurement (model.md, "Wear": the
#: ground truth of wear), stamped and framed like the measurement: one channel per fault
#: with a magnitude (``faults.Scenario.health_channels``, none without a fault).
HEALTH = "/fuel/health"
#: A prognoser's prediction at each measurement, stamped like it with its trial frame
#: (``PROGNOSIS_CHANNELS``); read by no controller.
PROGNOSIS = "/fuel/prognosis"
CONTRACT_TOPICS = (LEVELS, TRUE_LEVELS, VALVES, IMBALANCE, VALVE_CMD, DECISIONS, CLOCK,
                   TRIAL_EVENTS, DIAGNOSTICS, LEAK, DIAGNOSIS, ESTIMATED_LEVELS, APPLIED,
                   HEALTH, PROGNOSIS)
JOINT_STATE = "sensor_msgs/msg/JointState"
#: Every topic's message type, as ROS names it.
TOPIC_TYPES = {LEVELS: JOINT_STATE, TRUE_LEVELS: JOINT_STATE, VALVES: JOINT_STATE,
               IMBALANCE: JOINT_STATE, VALVE_CMD: JOINT_STATE, DECISIONS: JOINT_STATE,
               CLOCK: "rosgraph_msgs/msg/Clock",
               TRIAL_EVENTS: "diagnostic_msgs/msg/DiagnosticArray",
               DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
               LEAK: "diagnostic_msgs/msg/DiagnosticArray",
               DIAGNOSIS: "diagnostic_msgs/msg/DiagnosticArray", ESTIMATED_LEVELS: JOINT_STATE,
               APPLIED: JOINT_STATE, HEALTH: JOINT_STATE, PROGNOSIS: JOINT_STATE}
#: The announcements' writers keep their last hundred: a reliable reader that lags loses
#: none (a writer that keeps its newest only dropped the one a loaded recorder had not yet
#: acknowledged when the next trial's came: a trial's diagnosis went missing from its bag),
#: and a late joiner that wants the current one reads them with depth 1.
ANNOUNCEMENT_DEPTH = 100
#: What our writers offer: reliable, transient local, keep last ``WRITER_DEPTH[topic]``.
#: ``contract`` makes the QoS profiles of it; a bag written without DDS records it as the
#: offered QoS.
WRITER_DEPTH = {topic: ANNOUNCEMENT_DEPTH if topic in (LEAK, DIAGNOSIS) else 1000
                for topic in TOPIC_TYPES}
#: Topics any node may publish: a controller of the user's writes the first two, and
#: /diagnostics is the standard topic every diagnostic_updater writes.
OPEN_TOPICS = (VALVE_CMD, DECISIONS, DIAGNOSTICS)
#: The plant's truth: recorded and evaluated, read by no controller, estimator or
#: diagnoser (a controller that saw them would be told what it has to find out).
GROUND_TRUTH_TOPICS = (TRUE_LEVELS, HEALTH)

IMBALANCE_CHANNELS = ("imbalance",)
#: What a controller spent on each command, stamped like the command it goes with.
DECISION_CHANNELS = ("action", "decision_time_ms", "model_evaluations")
#: /fuel/applied: the times (s, from the trial's start) the command was decided at, was due
#: at (its delay and charged compute after) and applied from (NaN: the trial ended first),
#: and the compute it was charged (s of sim time).
APPLIED_CHANNELS = ("decided_time", "due_time", "applied_time", "charged_s")
#: /fuel/prognosis: the trial's predicted end time (s from its start: when the engines can
#: be fed no more or the fuel is at the goal) and the fuel stranded then, the first time a
#: fault crosses its failure threshold (NaN: none before the end), each followed by its
#: standard deviation, and the wall ms the prediction took (NaN: not said).
PROGNOSIS_CHANNELS = ("end_time", "end_time_std", "stranded_fuel", "stranded_fuel_std",
                      "threshold_time", "threshold_time_std", "decision_ms")

# Status names inside the DiagnosticArray messages.
TRIAL_STATUS = "trial"
LEAK_STATUS = "leak"
DIAGNOSIS_STATUS = "diagnosis"
#: A controller's refusal of a trial (on /diagnostics, level ERROR, key ``trial``).
CONTROLLER_STATUS = "controller"
#: The recorder's matched publishers per open topic (on /diagnostics).
RECORDER_STATUS = "recorder"
TRIAL_STARTED = "started"
TRIAL_ENDED = "ended"
#: The metrics a completed trial's end event carries (``metrics.trial_metrics``).
END_METRICS = ("max_imbalance", "total_imbalance", "stranded_fuel")


def applied_record(command: Applied) -> list[float]:
    """A command's /fuel/applied positions (``APPLIED_CHANNELS``) from the plant's record
    of it (``plant.Applied``)."""
    applied = float("nan") if command.applied is None else command.applied
    return [command.decided, command.due, applied, command.charged]


def sim_time_ns(step: int, dt: float) -> int:
    """Sim time of global step ``step`` in integral nanoseconds, so stamps compare exactly."""
    return round(step * dt * 1e9)


def stamp_ns(stamp: messages.Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def trial_frame(trial: int, run: str = "", start_ns: int | None = None) -> str:
    """``header.frame_id`` of the plant's state messages: the trial they belong to, the
    plant's run when it has a name, and the stamp the trial started at
    (``trial 3 of smoke_mpc #28000000000``). Topics arrive in no fixed order, so a
    controller cannot tell from /trial/events alone whether a measurement is the next
    step of the trial it knows or the first of the next one; trial numbers start at 0
    again with each run, and a trial run again (a node died while it ran) keeps its
    number: its start stamp tells it from the earlier start."""
    return f"trial {trial}" + (f" of {run}" if run else "") + (
        f" #{start_ns}" if start_ns is not None else "")


def _frame(msg: messages.JointState) -> tuple[str, int, int | None] | None:
    kind, _, rest = msg.header.frame_id.partition(" ")
    body, sep, start = rest.rpartition(" #")
    if not (sep and start.isdigit()):
        body, start = rest, ""
    number, _, run = body.partition(" of ")
    if kind != "trial" or not number.isdigit():
        return None
    return run, int(number), int(start) if start else None


@dataclass(frozen=True)
class StartedTrial:
    """A plant's trial as its start event tells it: what every node that follows the
    plant's trials (a controller, the estimator, the diagnoser) knows of one."""

    run: str
    number: int
    start_ns: int
    dt: float
    """The plant's substep."""
    seed: int
    """The plant's noise seed of the trial (a controller seeds itself from it)."""
    scenario_id: int
    control_period: float
    """The time between measurements (an event of an earlier version names none: dt)."""
    command_delay: float = 0.0
    """The time from a measurement to when the command answering it applies."""

    @classmethod
    def of_event(cls, values: dict[str, str], stamp_ns: int) -> StartedTrial:
        """The trial a start event's key-values and stamp describe."""
        dt = float(values["dt"])
        return cls(values.get("run", ""), int(values["trial"]), stamp_ns, dt,
                   int(values["seed"]), int(values["scenario_id"]),
                   float(values.get("control_period", dt)),
                   float(values.get("command_delay", 0.0)))

    @property
    def named(self) -> tuple[str, int]:
        """(run, number), as the plant's trial frames name it (``trial_of``)."""
        return self.run, self.number

    def step_index(self, stamp_ns: int) -> int:
        """The measurement a stamp of the trial is (0 at its start): the control periods
        up to it, the last one counted though it may be short (the trial's end, as
        ``FuelPlant.step_index`` counts it)."""
        # a stamp within a nanosecond of a period's end is at its end (stamps are rounded)
        return max(0, math.ceil((stamp_ns - self.start_ns - 1) / (self.control_period * 1e9)))

    def time_of(self, stamp_ns: int) -> float:
        """A stamp of the trial as time from its start."""
        return (stamp_ns - self.start_ns) / 1e9


def trial_of(msg: messages.JointState) -> tuple[str, int] | None:
    """(run, trial number) of a plant state message (None if it names no trial)."""
    found = _frame(msg)
    return found[:2] if found else None


def is_of_start(msg: messages.JointState, start_ns: int) -> bool:
    """Whether a plant state message belongs to the trial that started at ``start_ns``, as
    far as its frame says (one of an earlier version names no start: any may be it)."""
    found = _frame(msg)
    return found is not None and found[2] in (None, start_ns)


def read_channels(msg: messages.JointState, names: Sequence[str]) -> np.ndarray:
    """Values of ``msg`` in the order of ``names``; ValueError unless they match exactly."""
    if list(msg.name) != list(names):
        raise ValueError(f"expected channels {list(names)}, got {list(msg.name)}")
    if len(msg.position) != len(names):
        raise ValueError(f"expected {len(names)} positions, got {len(msg.position)}")
    return np.asarray(msg.position, dtype=float)


class CommandRejected(ValueError):
    """A valve command that must not be applied; ``reason`` is the counter it goes to."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


#: Counters of rejected input. ``stale_stamp`` answers a step already taken (or, in
#: realtime, is older than the last accepted command); ``future_stamp`` answers a step
#: not yet published. An answer to a trial's final state is not bad input, even one
#: that comes after the next trial has started: it is counted apart, as
#: ``ignored_after_end``.
REJECTION_REASONS = ("names", "length", "non_finite", "not_binary", "stale_stamp",
                     "future_stamp", "no_trial", "leak_message")


def parse_valve_command(msg: messages.JointState) -> np.ndarray:
    """The valve configuration a command asks for, or CommandRejected saying why not."""
    if list(msg.name) != list(fuel_system.VALVES):
        raise CommandRejected("names", f"expected {list(fuel_system.VALVES)}, "
                              f"got {list(msg.name)[:8]}")
    if len(msg.position) != len(fuel_system.VALVES):
        raise CommandRejected("length", f"expected 6 positions, got {len(msg.position)}")
    values = np.asarray(msg.position, dtype=float)
    if not np.all(np.isfinite(values)):
        raise CommandRejected("non_finite", f"positions {values.tolist()}")
    if not np.all((values == 0.0) | (values == 1.0)):
        raise CommandRejected("not_binary", f"positions must be 0 or 1, got {values.tolist()}")
    return values


def key_values(status: messages.DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def find_status(msg: messages.DiagnosticArray, name: str) -> dict[str, str] | None:
    """Key-values of the status called ``name`` in ``msg``, with its message under ''."""
    for status in msg.status:
        if status.name == name:
            return {"": status.message, **key_values(status)}
    return None


def scenario_fields(scenario: faults.Scenario, onset_key: str = "onset_step") -> dict:
    """The key-values that describe a scenario in an announcement or a trial event:
    ``scenario`` (canonical, each fault with its onset) and, for readers written for the
    paper's leaks, its first leak's ``fault`` number (0 without a leak), ``tank``,
    ``leak_constant`` and the step it applies from under ``onset_key`` (without a leak:
    the scenario's first onset)."""
    leak = scenario.leak
    return {"scenario": str(scenario), "fault": scenario.paper_fault,
            "tank": leak.component if leak else "none",
            "leak_constant": repr(float(leak.value if leak
                                        else fuel_system.DEFAULT_LEAK_CONSTANT)),
            onset_key: faults.time_text(leak.onset if leak else scenario.onset)}


def scenario_of(values: dict[str, str], onset_key: str = "onset_step") -> faults.Scenario:
    """The scenario of an announcement's or a trial event's key-values; FaultError (a
    ValueError) when it names none. Messages of earlier versions carry no ``scenario``:
    theirs is the paper's fault number with its leak constant and onset."""
    try:
        if "scenario" in values:
            return faults.parse(values["scenario"])
        return faults.paper_scenario(int(values["fault"]), float(values["leak_constant"]),
                                     float(values[onset_key]))
    except KeyError as missing:
        raise ValueError(f"missing field {missing}") from None


def leak_status(scenario: faults.Scenario, scenario_id: int) -> tuple[str, dict]:
    """(message, key-values) of the /fuel/leak status announcing ``scenario``."""
    return str(scenario), {**scenario_fields(scenario), "scenario_id": scenario_id}


def diagnosis_status(told: faults.Scenario, scenario_id: int,
                     found: dict | None = None) -> tuple[str, dict]:
    """(message, key-values) of the /fuel/diagnosis status: the scenario the controllers
    are told, each fault from the step it is known from (its onset plus the detection
    delay; ``effective_step`` for the first leak's). A diagnoser adds what it ``found``:
    ``decided_step`` (the measurement it spoke after; a controller acts on it from the
    next step on), ``confidence``, ``candidates`` and what the decision cost. A scenario
    with faults that grow adds ``growth_rates``, what a diagnoser of wear estimates of a
    ramp (the scenario writes it as growing to a full size over a time): each one's
    ``faults.growth_rate`` after what it strikes (``Fault.struck_text``), joined by ``; ``
    (``tank T2:0.0125; T1's pump:0.1``)."""
    rates = {"growth_rates": "; ".join(f"{f.struck_text()}:{faults.growth_rate(f)!r}"
                                       for f in told.faults if f.ramp)} if told.grows else {}
    return (f"diagnosed {told}", {**scenario_fields(told, "effective_step"),
                                  "scenario_id": scenario_id, **rates, **(found or {})})


def growth_rates(values: dict[str, str]) -> dict[str, float]:
    """The ``growth_rates`` of a diagnosis status's key-values (``diagnosis_status``): each
    growing fault's rate by what it strikes (``Fault.struck_text``); empty where none grows.
    ValueError for a malformed one."""
    found = {}
    for item in filter(None, values.get("growth_rates", "").split("; ")):
        struck, colon, rate = item.rpartition(":")
        if not colon or not struck:
            raise ValueError(f"growth rate {item!r} is not 'WHAT IT STRIKES:RATE'")
        found[struck] = float(rate)
    return found


def leak_announcement(stamp_ns: int, scenario: faults.Scenario,
                      scenario_id: int) -> messages.DiagnosticArray:
    """The /fuel/leak message that arms the plant with ``scenario`` for its next trial."""
    return messages.status_array(stamp_ns, LEAK_STATUS, *leak_status(scenario, scenario_id))


def diagnosis_announcement(stamp_ns: int, told: faults.Scenario, scenario_id: int,
                           found: dict | None = None) -> messages.DiagnosticArray:
    """The /fuel/diagnosis message: what the controllers are told (``diagnosis_status``)."""
    return messages.status_array(stamp_ns, DIAGNOSIS_STATUS,
                                 *diagnosis_status(told, scenario_id, found))


def controller_refusal(trial: int, run: str, node: str,
                       reason: str) -> messages.DiagnosticArray:
    """A controller's word on /diagnostics that it will not act in a trial (level ERROR):
    the graph ends the trial as failed, and the evaluation says why."""
    return messages.status_array(0, CONTROLLER_STATUS, reason,
                                 {"trial": trial, "run": run, "node": node},
                                 level=messages.ERROR)


def decided_step(values: dict[str, str]) -> int | None:
    """The step a diagnoser's diagnosis was decided at (None: an oracle's, known from the
    start of its trial)."""
    return int(values["decided_step"]) if "decided_step" in values else None


#: The step a diagnoser's first verdict of a trial is decided at: it is said at the
#: trial's start, before any measurement (``"none"``, unless the diagnoser knows better).
TRIAL_START_VERDICT = -1


def add_diagnosis(diagnoses: dict[int, list[tuple[int | None, faults.Scenario]]],
                  scenario_id: int, decided: int | None, told: faults.Scenario) -> None:
    """Keep a diagnosis among the newest scenario's (decided step, scenario), in the order
    they came. An earlier scenario's is dropped (a diagnoser started late replays its
    history); a diagnoser's verdict at a trial's start begins the list again, so a trial
    run again under its scenario (a node died while it ran) goes by its own verdicts, not
    by those of its earlier start."""
    if diagnoses and scenario_id < max(diagnoses):
        return
    if scenario_id not in diagnoses:
        diagnoses.clear()  # only the newest scenario can still start
    if decided == TRIAL_START_VERDICT or scenario_id not in diagnoses:
        diagnoses[scenario_id] = []
    diagnoses[scenario_id].append((decided, told))


def applicable(diagnoses: list[tuple[int | None, faults.Scenario]],
               step: int, wait: bool = False) -> faults.Scenario | None:
    """What a controller acting on the measurement of ``step`` goes by, among a trial's
    diagnoses (decided step, scenario) in the order they came: an oracle's, or a
    diagnoser's latest decided at ``step - 1`` or before (the protocol's one step of
    delay: the step need not wait for its own verdict), or at ``step`` or before when it
    ``wait``s (the condition's ``diagnosis_wait``); None while that one is still to come."""
    last = step if wait else step - 1
    told = None
    for decided, scenario in diagnoses:
        if decided is None:
            return scenario
        if decided <= last:
            told = scenario
    newest = max((d for d, _ in diagnoses if d is not None), default=None)
    return told if newest is not None and newest >= last else None


def parse_leak(values: dict[str, str],
               step_key: str = "onset_step") -> tuple[faults.Scenario, int]:
    """(Scenario, scenario_id) from the key-values of a leak or diagnosis status;
    ValueError when a field is missing or names no scenario. For a diagnosis of an earlier
    version, ``step_key`` is ``effective_step``: the step its leak is known from."""
    scenario = scenario_of(values, step_key)
    try:
        return scenario, int(values["scenario_id"])
    except KeyError as missing:
        raise ValueError(f"missing field {missing}") from None


def parse_diagnosis(msg: messages.DiagnosticArray) -> tuple[faults.Scenario, int]:
    """(the scenario as the controllers know it, each fault from the step it is known
    from; scenario_id) of a /fuel/diagnosis message, or ValueError saying why not."""
    values = find_status(msg, DIAGNOSIS_STATUS)
    if values is None:
        raise ValueError("no 'diagnosis' status")
    return parse_leak(values, step_key="effective_step")
