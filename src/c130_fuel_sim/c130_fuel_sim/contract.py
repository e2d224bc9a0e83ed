"""The topic contract of the C-130 graph: names, message types, QoS, and the codecs
between messages and arrays. Every node, test and tool imports it from here.

Streams (recorded; RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1000), all stamped with sim time
``k * dt``. Transient local because in lockstep a sample is never sent twice: a reader
that the writer matches only after publishing (DDS discovery is not symmetric) still
gets the measurement it must answer, and the writer the command it waits for. The deep
history lets a reader that must see everything (recorder, evaluation: ``COMPLETE_QOS``,
KEEP_ALL) fall a thousand samples behind before anything is lost:

=====================  ==========================  ==========  ===========================
topic                  type                        publisher   subscribers
=====================  ==========================  ==========  ===========================
/fuel/levels           sensor_msgs/JointState      plant       controllers, recorder
/fuel/true_levels      sensor_msgs/JointState      plant       recorder, tests (never a controller)
/fuel/valves           sensor_msgs/JointState      plant       recorder
/fuel/imbalance        sensor_msgs/JointState      plant       recorder
/fuel/valve_cmd        sensor_msgs/JointState      controller  plant, recorder
/controller/decisions  sensor_msgs/JointState      controller  recorder, evaluation
/clock                 rosgraph_msgs/Clock         plant       anyone with use_sim_time
=====================  ==========================  ==========  ===========================

Events (RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1000: a node that joins late, or a reader
the plant's writer matches only after it has published, still gets them; under load a
match can come seconds, several trials, late):
/trial/events (plant -> campaign, controllers, recorder: trial started / ended) and
/diagnostics (plant -> anyone: armed scenario, rejected commands, missed deadlines),
both diagnostic_msgs/DiagnosticArray.

Announcements (TRANSIENT_LOCAL, depth 1, so late joiners see the current one):
/fuel/leak (fault injector -> plant) and /fuel/diagnosis (fault injector -> controllers),
both diagnostic_msgs/DiagnosticArray with one status whose key-values name the fault.

JointState is the one common_interfaces type that carries a header, channel names and
values together; only ``name`` and ``position`` are used. Lockstep protocol: the plant
publishes /fuel/levels for step k with stamp t_k and waits; a controller answers on
/fuel/valve_cmd with ``header.stamp = t_k`` (and its name in ``header.frame_id``); the
plant steps with that command, or holds the valves when none came within its timeout.
"""
from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from . import model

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

STREAM_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: For readers that must not drop a sample however far behind they fall.
COMPLETE_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: A controller reads only the newest measurement: in realtime mode it answers that one
#: and the ones it had no time for are dropped (in lockstep there is only ever one).
NEWEST_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
EVENT_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
LATCHED_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: Every topic of the contract with its type and QoS: what the recorder subscribes to.
TOPICS = {
    LEVELS: (JointState, STREAM_QOS),
    TRUE_LEVELS: (JointState, STREAM_QOS),
    VALVES: (JointState, STREAM_QOS),
    IMBALANCE: (JointState, STREAM_QOS),
    VALVE_CMD: (JointState, STREAM_QOS),
    DECISIONS: (JointState, STREAM_QOS),
    CLOCK: (Clock, STREAM_QOS),
    TRIAL_EVENTS: (DiagnosticArray, EVENT_QOS),
    DIAGNOSTICS: (DiagnosticArray, EVENT_QOS),
    LEAK: (DiagnosticArray, LATCHED_QOS),
    DIAGNOSIS: (DiagnosticArray, LATCHED_QOS),
}

IMBALANCE_CHANNELS = ("imbalance",)
#: What a controller spent on each command, stamped like the command it goes with.
DECISION_CHANNELS = ("action", "decision_time_ms", "model_evaluations")

# Status names inside the DiagnosticArray messages.
TRIAL_STATUS = "trial"
LEAK_STATUS = "leak"
DIAGNOSIS_STATUS = "diagnosis"
TRIAL_STARTED = "started"
TRIAL_ENDED = "ended"


def sim_time(step: int, dt: float) -> Time:
    """The stamp of global step ``step``; integral nanoseconds so stamps compare exactly."""
    ns = round(step * dt * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def trial_frame(trial: int) -> str:
    """``header.frame_id`` of the plant's state messages: the trial they belong to. Topics
    arrive in no fixed order, so a controller cannot tell from /trial/events alone whether
    a measurement is the next step of the trial it knows or the first of the next one."""
    return f"trial {trial}"


def trial_of(msg) -> int | None:
    """The trial a plant state message belongs to (None if it does not say)."""
    kind, _, number = msg.header.frame_id.partition(" ")
    return int(number) if kind == "trial" and number.isdigit() else None


def stamp_ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def channels_msg(stamp: Time, names, values, frame_id: str = "") -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(v) for v in values]
    return msg


def levels_msg(stamp: Time, levels, frame_id: str = "") -> JointState:
    return channels_msg(stamp, model.TANKS, levels, frame_id)


def valves_msg(stamp: Time, valves, frame_id: str = "") -> JointState:
    return channels_msg(stamp, model.VALVES, valves, frame_id)


def read_channels(msg: JointState, names) -> np.ndarray:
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
#: not yet published. An answer to a trial's final state is not bad input: it is
#: counted apart, as ``ignored_after_end``.
REJECTION_REASONS = ("names", "length", "non_finite", "not_binary", "stale_stamp",
                     "future_stamp", "no_trial", "leak_message")


def parse_valve_command(msg: JointState) -> np.ndarray:
    """The valve configuration a command asks for, or CommandRejected saying why not."""
    if list(msg.name) != list(model.VALVES):
        raise CommandRejected("names", f"expected {list(model.VALVES)}, got {list(msg.name)[:8]}")
    if len(msg.position) != len(model.VALVES):
        raise CommandRejected("length", f"expected 6 positions, got {len(msg.position)}")
    values = np.asarray(msg.position, dtype=float)
    if not np.all(np.isfinite(values)):
        raise CommandRejected("non_finite", f"positions {values.tolist()}")
    if not np.all((values == 0.0) | (values == 1.0)):
        raise CommandRejected("not_binary", f"positions must be 0 or 1, got {values.tolist()}")
    return values


def key_values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def status_array(stamp: Time, name: str, message: str, values: dict,
                 level: bytes = DiagnosticStatus.OK) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = [DiagnosticStatus(
        level=level, name=name, message=message, hardware_id="c130_fuel",
        values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])]
    return msg


def find_status(msg: DiagnosticArray, name: str) -> dict[str, str] | None:
    """Key-values of the status called ``name`` in ``msg``, with its message under ''."""
    for status in msg.status:
        if status.name == name:
            return {"": status.message, **key_values(status)}
    return None


def leak_msg(stamp: Time, leak: model.Leak, scenario_id: int) -> DiagnosticArray:
    return status_array(stamp, LEAK_STATUS, f"leak in {leak.tank}" if leak.fault else "no leak", {
        "fault": leak.fault, "tank": leak.tank, "leak_constant": repr(float(leak.leak_constant)),
        "onset_step": leak.onset_step, "scenario_id": scenario_id})


def diagnosis_msg(stamp: Time, leak: model.Leak, effective_step: int,
                  scenario_id: int) -> DiagnosticArray:
    """What the diagnoser tells controllers: the fault and the trial step it is known from."""
    return status_array(stamp, DIAGNOSIS_STATUS, f"diagnosed {leak.tank}", {
        "fault": leak.fault, "tank": leak.tank, "leak_constant": repr(float(leak.leak_constant)),
        "effective_step": effective_step, "scenario_id": scenario_id})


def parse_leak(values: dict[str, str], step_key: str = "onset_step") -> tuple[model.Leak, int]:
    """(Leak, scenario_id) from the key-values of a leak or diagnosis status; ValueError
    when a field is missing or out of range. For a diagnosis, ``step_key`` is
    ``effective_step`` and becomes the Leak's onset as the controller sees it."""
    try:
        leak = model.Leak(fault=int(values["fault"]),
                          leak_constant=float(values["leak_constant"]),
                          onset_step=int(values[step_key]))
        scenario_id = int(values["scenario_id"])
    except KeyError as missing:
        raise ValueError(f"missing field {missing}") from None
    if not math.isfinite(leak.leak_constant):
        raise ValueError("leak_constant must be finite")
    return leak, scenario_id
