"""The topic contract of the C-130 graph: names, message types, QoS, and the codecs
between messages and arrays. Every node imports it from here; the names and readers live
in ``protocol`` (no ROS), re-exported here, so ROS-free code reads the same contract.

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
/diagnostics (plant -> anyone: armed scenario, rejected commands, missed deadlines; the
recorder's and our controllers' links and a controller's refusals), both
diagnostic_msgs/DiagnosticArray.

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

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from . import fuel_system
from .protocol import *  # noqa: F401,F403  (the names and readers, one import for the nodes)
from .protocol import (
    DIAGNOSIS_STATUS,
    JOINT_STATE,
    LEAK_STATUS,
    OPEN_TOPICS,
    TOPIC_TYPES,
    WRITER_DEPTH,
    diagnosis_status,
    leak_status,
    sim_time_ns,
)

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
#: Readers of the topics any node may publish (a user's controller writes /fuel/valve_cmd
#: and /controller/decisions; anything may write the standard /diagnostics) request no more
#: than ``create_publisher(Msg, topic, 10)`` offers: reliable, volatile. A transient-local
#: reader would refuse such a publisher outright (DDS only logs a warning).
OPEN_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
#: The same for a reader that must see everything (the recorder, the trial client).
OPEN_COMPLETE_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)

_MESSAGE_TYPES = {JOINT_STATE: JointState, "rosgraph_msgs/msg/Clock": Clock,
                  "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray}
#: Every topic of the contract with its type and QoS (protocol's types and writer depths):
#: what the recorder subscribes to.
TOPICS = {topic: (_MESSAGE_TYPES[type_name],
                  LATCHED_QOS if WRITER_DEPTH[topic] == 1 else
                  EVENT_QOS if type_name.startswith("diagnostic_msgs/") else STREAM_QOS)
          for topic, type_name in TOPIC_TYPES.items()}


def complete_reader_qos(topic: str) -> QoSProfile:
    """What a reader that must not lose a sample of ``topic`` requests: transient local for
    the streams only our nodes write (a late match still gets what was sent), volatile for
    the open topics (so any publisher matches)."""
    return OPEN_COMPLETE_QOS if topic in OPEN_TOPICS else COMPLETE_QOS


def time_of(ns: int) -> Time:
    """A stamp of integral nanoseconds, so stamps compare exactly."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def sim_time(step: int, dt: float) -> Time:
    """The stamp of global step ``step``."""
    return time_of(sim_time_ns(step, dt))


def channels_msg(stamp: Time, names, values, frame_id: str = "") -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(v) for v in values]
    return msg


def levels_msg(stamp: Time, levels, frame_id: str = "") -> JointState:
    return channels_msg(stamp, fuel_system.TANKS, levels, frame_id)


def valves_msg(stamp: Time, valves, frame_id: str = "") -> JointState:
    return channels_msg(stamp, fuel_system.VALVES, valves, frame_id)


def status_array(stamp: Time, name: str, message: str, values: dict,
                 level: bytes = DiagnosticStatus.OK) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = [DiagnosticStatus(
        level=level, name=name, message=message, hardware_id="c130_fuel",
        values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])]
    return msg


def leak_msg(stamp: Time, scenario, scenario_id: int) -> DiagnosticArray:
    return status_array(stamp, LEAK_STATUS, *leak_status(scenario, scenario_id))


def diagnosis_msg(stamp: Time, told, scenario_id: int, found: dict | None = None
                  ) -> DiagnosticArray:
    """What a diagnosis tells controllers: the scenario, each fault from the trial step it
    is known from (``found``: a diagnoser's own fields, ``protocol.diagnosis_status``)."""
    return status_array(stamp, DIAGNOSIS_STATUS, *diagnosis_status(told, scenario_id, found))
