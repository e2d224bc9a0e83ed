"""The contract's message types as plain records, with no ROS in them: the fields of
``sensor_msgs/JointState``, ``diagnostic_msgs/DiagnosticArray`` and ``rosgraph_msgs/Clock``
under the names ROS gives them. What the protocol builds (a trial event, an announcement)
is one of these, so the plant node (which turns it into an rclpy message,
``contract.ros_message``) and the in-process transport (which encodes it to CDR,
``cdr``) send the same fields; and what the protocol's readers take is
anything with these fields: an rclpy message, or one of these decoded from a bag.
"""
from __future__ import annotations

from dataclasses import dataclass, field

#: ``DiagnosticStatus.level`` values (ROS writes them as a byte).
OK, WARN, ERROR, STALE = range(4)
#: Every status the project publishes names this hardware.
HARDWARE_ID = "c130_fuel"


@dataclass(slots=True)
class Time:
    sec: int = 0
    nanosec: int = 0

    @classmethod
    def of_ns(cls, ns: int) -> Time:
        """A stamp of integral nanoseconds, so stamps compare exactly."""
        return cls(ns // 1_000_000_000, ns % 1_000_000_000)


@dataclass(slots=True)
class Header:
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass(slots=True)
class JointState:
    """Only ``name`` and ``position`` carry the contract's channels."""

    header: Header = field(default_factory=Header)
    name: list[str] = field(default_factory=list)
    position: list[float] = field(default_factory=list)
    velocity: list[float] = field(default_factory=list)
    effort: list[float] = field(default_factory=list)


@dataclass(slots=True)
class KeyValue:
    key: str = ""
    value: str = ""


@dataclass(slots=True)
class DiagnosticStatus:
    level: int = OK
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: list[KeyValue] = field(default_factory=list)


@dataclass(slots=True)
class DiagnosticArray:
    header: Header = field(default_factory=Header)
    status: list[DiagnosticStatus] = field(default_factory=list)


@dataclass(slots=True)
class Clock:
    clock: Time = field(default_factory=Time)


def channels(stamp_ns: int, names, values, frame_id: str = "") -> JointState:
    """A JointState of the contract: one channel per name, its value in ``position``."""
    return JointState(Header(Time.of_ns(stamp_ns), frame_id), list(names),
                      [float(v) for v in values])


def status_array(stamp_ns: int, name: str, message: str, values: dict,
                 level: int = OK) -> DiagnosticArray:
    """A DiagnosticArray of one status of ours: every announcement, trial event and
    account of a node is one (the values as text, in their order)."""
    return DiagnosticArray(Header(Time.of_ns(stamp_ns)), [DiagnosticStatus(
        level, name, message, HARDWARE_ID,
        [KeyValue(str(k), str(v)) for k, v in values.items()])])
