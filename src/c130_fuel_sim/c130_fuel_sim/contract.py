"""The topic contract of the C-130 graph as ROS sees it: the message types, the QoS
profiles and the rclpy messages the nodes publish. The names, the readers and the builders
of the contract live in ``protocol`` (no ROS, so ROS-free code reads the same contract);
what protocol builds as a ``messages`` record, ``ros_message`` turns into the rclpy one.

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
/fuel/health           sensor_msgs/JointState      plant       recorder (never a controller)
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

from . import faults, fuel_system, messages, protocol


def qos(depth: int | None, durable: bool = True, reliable: bool = True) -> QoSProfile:
    """Every profile of the project, from what differs between them: the history kept
    (``depth`` samples; None keeps all), whether a late reader gets what was sent before
    it matched (transient local, else volatile), and reliable or best-effort delivery."""
    return QoSProfile(
        depth=1 if depth is None else depth,
        history=HistoryPolicy.KEEP_ALL if depth is None else HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if durable else DurabilityPolicy.VOLATILE)


#: Our writers of the streams and events, and the readers that keep up: the writer keeps
#: its last thousand samples for readers that match late or fall behind.
STREAM_QOS = qos(1000)
#: For readers that must not drop a sample however far behind they fall.
COMPLETE_QOS = qos(None)
#: The announcements (their writer keeps its newest only, for late joiners), and a
#: controller's reader of the measurements: in realtime mode it answers the newest and
#: the ones it had no time for are dropped (in lockstep there is only ever one).
NEWEST_QOS = qos(1)
#: Readers of the topics any node may publish (a user's controller writes /fuel/valve_cmd
#: and /controller/decisions; anything may write the standard /diagnostics) request no more
#: than ``create_publisher(Msg, topic, 10)`` offers: reliable, volatile. A transient-local
#: reader would refuse such a publisher outright (DDS only logs a warning).
OPEN_QOS = qos(1000, durable=False)
#: The same for a reader that must see everything (the recorder, the trial client).
OPEN_COMPLETE_QOS = qos(None, durable=False)

_MESSAGE_TYPES = {protocol.JOINT_STATE: JointState, "rosgraph_msgs/msg/Clock": Clock,
                  "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray}
#: Every topic of the contract with its type and the QoS our writers offer on it
#: (``protocol.WRITER_DEPTH``): what the recorder subscribes to.
TOPICS = {topic: (_MESSAGE_TYPES[type_name], qos(protocol.WRITER_DEPTH[topic]))
          for topic, type_name in protocol.TOPIC_TYPES.items()}


def complete_reader_qos(topic: str) -> QoSProfile:
    """What a reader that must not lose a sample of ``topic`` requests: transient local for
    the streams only our nodes write (a late match still gets what was sent), volatile for
    the open topics (so any publisher matches)."""
    return OPEN_COMPLETE_QOS if topic in protocol.OPEN_TOPICS else COMPLETE_QOS


def time_of(ns: int) -> Time:
    """A stamp of integral nanoseconds, so stamps compare exactly."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def sim_time(step: int, dt: float) -> Time:
    """The stamp of global step ``step``."""
    return time_of(protocol.sim_time_ns(step, dt))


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


def ros_message(record: messages.DiagnosticArray) -> DiagnosticArray:
    """The rclpy message of a DiagnosticArray record (``messages``), field for field."""
    msg = DiagnosticArray()
    msg.header.stamp = Time(sec=record.header.stamp.sec, nanosec=record.header.stamp.nanosec)
    msg.header.frame_id = record.header.frame_id
    msg.status = [DiagnosticStatus(
        level=bytes([status.level]), name=status.name, message=status.message,
        hardware_id=status.hardware_id,
        values=[KeyValue(key=kv.key, value=kv.value) for kv in status.values])
        for status in record.status]
    return msg


def status_array(stamp_ns: int, name: str, message: str, values: dict,
                 level: int = messages.OK) -> DiagnosticArray:
    """``messages.status_array`` as the rclpy message a node publishes."""
    return ros_message(messages.status_array(stamp_ns, name, message, values, level))


def leak_msg(stamp_ns: int, scenario: faults.Scenario, scenario_id: int) -> DiagnosticArray:
    return ros_message(protocol.leak_announcement(stamp_ns, scenario, scenario_id))


def diagnosis_msg(stamp_ns: int, told: faults.Scenario, scenario_id: int,
                  found: dict | None = None) -> DiagnosticArray:
    """What a diagnosis tells controllers: the scenario, each fault from the trial step it
    is known from (``found``: a diagnoser's own fields, ``protocol.diagnosis_status``)."""
    return ros_message(protocol.diagnosis_announcement(stamp_ns, told, scenario_id, found))
