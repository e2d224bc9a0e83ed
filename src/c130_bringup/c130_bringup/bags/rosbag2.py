"""What makes our MCAP files rosbag2 bags: the ros2 profile's schema text, the QoS
metadata and ``metadata.yaml`` (rosbag2 format version 9, as ROS 2 Jazzy writes).

No ROS runtime here; the ``.msg`` files come from the packages' share directories
(the ROS 2 wheels install them under ``<venv>/share/<pkg>/msg/``).
"""
from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

from c130_fuel_sim import protocol

if TYPE_CHECKING:  # the recorder node hands rclpy's; the rest of the bags need no ROS
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile

ROSBAG2_VERSION = 9
SEPARATOR = "=" * 80 + "\n"
PRIMITIVE_TYPES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
                   "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"}
# The first word of a field line: "std_msgs/Header header", "float64[] position".
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
#: rmw's "infinite" duration, as rosbag2 writes it for a QoS policy left at its default.
INFINITE = {"sec": 9223372036, "nsec": 854775807}


def _split(type_name: str) -> tuple[str, str]:
    """('sensor_msgs', 'JointState') from 'sensor_msgs/msg/JointState' or 'sensor_msgs/JointState'."""
    parts = type_name.split("/")
    if len(parts) not in (2, 3) or (len(parts) == 3 and parts[1] != "msg"):
        raise ValueError(f"not a message type name: {type_name!r}")
    return parts[0], parts[-1]


def _msg_text(package: str, name: str) -> str:
    # imported here: reading a bag (bag_files) needs no ROS, writing one needs the .msg files
    from ament_index_python.packages import get_package_share_directory
    return (Path(get_package_share_directory(package)) / "msg" / f"{name}.msg").read_text()


def _dependencies(text: str, package: str) -> list[str]:
    """The message types a .msg text uses, sorted, each as 'pkg/Type'."""
    found = set()
    for field_type in _FIELD_TYPE.findall(text):
        if field_type not in PRIMITIVE_TYPES:
            found.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(found)


def message_definition(type_name: str) -> str:
    """The full definition rosbag2 stores as a ros2msg schema: the type's .msg text, then
    each type it depends on (depth first, each once, in sorted order) after a line of 80
    '=' and 'MSG: pkg/Type'."""
    seen: set[str] = set()

    def expand(package: str, name: str) -> str:
        text = _msg_text(package, name)
        result = text
        for dependency in _dependencies(text, package):
            if dependency not in seen:
                seen.add(dependency)
                result += "\n" + SEPARATOR + f"MSG: {dependency}\n" + expand(*_split(dependency))
        return result

    return expand(*_split(type_name))


def _duration(duration: Duration) -> dict:
    """A QoS duration (rclpy Duration) as rosbag2 writes it; 0 (the default) is infinite."""
    ns = duration.nanoseconds
    return dict(INFINITE) if ns == 0 else {"sec": ns // 1_000_000_000,
                                          "nsec": ns % 1_000_000_000}


def qos_dicts(profiles: Iterable[QoSProfile]) -> list[dict]:
    """rclpy QoSProfiles as the list rosbag2 (format 9) records for a topic."""
    return [{
        "history": profile.history.name.lower(),
        "depth": int(profile.depth),
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": _duration(profile.deadline),
        "lifespan": _duration(profile.lifespan),
        "liveliness": profile.liveliness.name.lower(),
        "liveliness_lease_duration": _duration(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    } for profile in profiles]


def writer_qos(topic: str) -> list[dict]:
    """What our writers offer on ``topic`` (``protocol.WRITER_DEPTH``), as ``qos_dicts``
    gives it for a DDS publisher: the offered QoS of a bag written without DDS."""
    return [{"history": "keep_last", "depth": protocol.WRITER_DEPTH[topic],
             "reliability": "reliable", "durability": "transient_local",
             "deadline": dict(INFINITE), "lifespan": dict(INFINITE), "liveliness": "automatic",
             "liveliness_lease_duration": dict(INFINITE),
             "avoid_ros_namespace_conventions": False}]


#: libyaml's emitter where PyYAML has it (its wheels do): the same text, 3 times faster, and
#: a bag's metadata.yaml is rewritten at every trial's end.
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def _dump(data: object) -> str:
    return yaml.dump(data, Dumper=_DUMPER, default_flow_style=False, sort_keys=False)


def dump_qos(dicts: list[dict]) -> str:
    """The ``offered_qos_profiles`` channel metadata of the ros2 MCAP profile."""
    return _dump(dicts)


def bag_metadata(files: list[dict], topics: list[dict],
                 custom_data: dict[str, str] | None = None) -> dict:
    """``metadata.yaml`` for a bag of one or more files (rosbag2 splits a bag into
    ``bag_0.mcap``, ``bag_1.mcap``, ...). ``files``: dicts with path, start_ns, end_ns and
    message_count, in order; ``topics``: dicts with name, type, offered_qos_profiles (list
    of dicts), type_description_hash and message_count (over every file)."""
    count = sum(t["message_count"] for t in topics)
    held = [f for f in files if f["message_count"]] or files[-1:]  # an empty file's times
    start_ns = min(f["start_ns"] for f in held)                    # are when it was made
    end_ns = max(f["end_ns"] for f in held)
    return {"rosbag2_bagfile_information": {
        "version": ROSBAG2_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": max(0, end_ns - start_ns)},
        "starting_time": {"nanoseconds_since_epoch": start_ns},
        "message_count": count,
        "topics_with_message_count": [{
            "topic_metadata": {
                "name": t["name"], "type": t["type"], "serialization_format": "cdr",
                "offered_qos_profiles": t["offered_qos_profiles"],
                "type_description_hash": t["type_description_hash"]},
            "message_count": t["message_count"]} for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f["path"] for f in files],
        "files": [{"path": f["path"],
                   "starting_time": {"nanoseconds_since_epoch": f["start_ns"]},
                   "duration": {"nanoseconds": max(0, f["end_ns"] - f["start_ns"])},
                   "message_count": f["message_count"]} for f in files],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": "jazzy",
    }}


def bag_files(directory: str | Path) -> list[Path]:
    """The ``.mcap`` files of a bag directory in their order: as its ``metadata.yaml``
    lists them, then any it does not list (a file whose writer died before it rewrote the
    metadata), by their split index (``bag_10`` after ``bag_9``)."""
    directory = Path(directory)
    listed = []
    metadata = directory / "metadata.yaml"
    if metadata.exists():
        info = yaml.safe_load(metadata.read_text()) or {}
        listed = [directory / name for name in
                  info.get("rosbag2_bagfile_information", {}).get("relative_file_paths", [])]

    def index(path: Path) -> tuple[int, str]:
        tail = path.stem.rpartition("_")[2]
        return (int(tail) if tail.isdigit() else -1, path.name)
    return [path for path in listed if path.exists()] + sorted(
        (path for path in directory.glob("*.mcap") if path not in listed), key=index)


def dump_metadata(metadata: dict) -> str:
    return _dump(metadata)
