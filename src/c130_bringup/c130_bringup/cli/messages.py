"""Messages as ros2cli shows and takes them, with no graph and no rclpy: a message as the
YAML document ``ros2 topic echo`` prints, a message filled from the YAML ``ros2 topic pub``
takes, and a message class from its type name.

Written for this project (rosidl_runtime_py, which ros2cli uses, has no wheel here); the
output follows its conventions: fields in definition order, block style, arrays, bytes
and strings longer than ``truncate_length`` cut with ``...``, a byte as the character
of its value.
"""
from __future__ import annotations

import array
import importlib
import sys
import time
from collections.abc import Callable

import numpy as np
import yaml

#: ``ros2 topic echo`` cuts longer arrays, bytes and strings unless told otherwise.
DEFAULT_TRUNCATE_LENGTH = 128
_FLOAT_TYPES = {"float", "double"}
_BYTE_TYPES = {"octet", "byte"}
TIME_TYPE = "builtin_interfaces/Time"
HEADER_TYPE = "std_msgs/Header"


def message_class(type_name: str):
    """The class of 'sensor_msgs/msg/JointState' (or 'sensor_msgs/JointState');
    ValueError for anything that names no message type installed here."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts.insert(1, "msg")
    if len(parts) != 3 or parts[1] != "msg" or not all(parts):
        raise ValueError(f"The message type '{type_name}' is invalid")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError):
        raise ValueError(f"The message type '{type_name}' is invalid") from None


def is_message(value) -> bool:
    return hasattr(type(value), "get_fields_and_field_types")


def _is_sequence(value) -> bool:
    return isinstance(value, (list, tuple, array.array, np.ndarray))


def message_to_dict(msg, truncate_length: int | None = None, no_arr: bool = False,
                    no_str: bool = False) -> dict:
    """The message's fields in definition order, as plain YAML-able values."""
    return {name: _plain(getattr(msg, name), kind, truncate_length, no_arr, no_str)
            for name, kind in msg.get_fields_and_field_types().items()}


def _plain(value, kind: str, truncate_length, no_arr, no_str):
    if is_message(value):
        return message_to_dict(value, truncate_length, no_arr, no_str)
    cut = truncate_length is not None and len(value) > truncate_length \
        if isinstance(value, (bytes, str)) or _is_sequence(value) else False
    if isinstance(value, bytes):
        value = "".join(chr(byte) for byte in value)
    if isinstance(value, str):
        if no_str:
            return f"<string length: {len(value)}>"
        return value[:truncate_length] + "..." if cut else value
    if _is_sequence(value):
        if no_arr:
            return f"<{kind}, length: {len(value)}>"
        items = list(value[:truncate_length] if cut else value)
        element = _element_kind(kind)
        return [_plain(item.item() if isinstance(item, np.generic) else item, element,
                       truncate_length, no_arr, no_str) for item in items] + (["..."] if cut
                                                                               else [])
    return value.item() if isinstance(value, np.generic) else value


def message_to_yaml(msg, truncate_length: int | None = None, no_arr: bool = False,
                    no_str: bool = False, flow_style: bool = False) -> str:
    """The message as one YAML document, as ``ros2 topic echo`` prints it (before its
    ``---``)."""
    return yaml.safe_dump(message_to_dict(msg, truncate_length, no_arr, no_str),
                          allow_unicode=True, width=sys.maxsize, sort_keys=False,
                          default_flow_style=flow_style)


def _element_kind(kind: str) -> str:
    """'double' from 'sequence<double>', 'sequence<double, 6>' or 'double[6]'."""
    if kind.startswith("sequence<"):
        return kind[len("sequence<"):-1].split(",")[0].strip()
    return kind.split("[")[0]


def _message_kind(kind: str) -> bool:
    return "/" in kind


def set_message_fields(msg, values, path: str = "") -> list[Callable[[int], None]]:
    """Fill ``msg`` from ``values`` (a dict, as YAML gives it), field by field, nested
    messages and lists of them included; a whole number for a floating-point field is
    taken as that number. ``now`` for a builtin_interfaces/Time field and ``auto`` for a
    std_msgs/Header stand for the time of publication, as in ``ros2 topic pub``: the
    returned setters stamp them (each takes nanoseconds since the epoch; call them
    before each publication). ValueError naming the field for anything else."""
    if not isinstance(values, dict):
        raise ValueError("The passed value needs to be a dictionary in YAML format")
    fields = msg.get_fields_and_field_types()
    stampers: list[Callable[[int], None]] = []
    for name, value in values.items():
        where = f"{path}{name}"
        if name not in fields:
            raise ValueError(f"{type(msg).__name__} has no field '{where}' (its fields: "
                             f"{', '.join(fields)})")
        kind = fields[name]
        if _message_kind(kind) and not _is_sequence(getattr(msg, name)):
            stampers += _set_message_field(msg, name, kind, value, where)
            continue
        if _message_kind(kind):
            if not isinstance(value, list):
                raise ValueError(f"field '{where}' takes a list of {_element_kind(kind)}")
            cls = message_class(_element_kind(kind))
            items = []
            for index, item in enumerate(value):
                items.append(cls())
                stampers += set_message_fields(items[-1], item, f"{where}[{index}].")
            value = items
        else:
            value = _coerce(_element_kind(kind) if isinstance(value, list) else kind, value)
        _assign(msg, name, value, where)
    return stampers


def _set_message_field(msg, name: str, kind: str, value, where: str) -> list:
    if kind == TIME_TYPE and value == "now":
        def stamp(ns: int, msg=msg, name=name) -> None:
            setattr(msg, name, type(getattr(msg, name))(sec=ns // 10**9, nanosec=ns % 10**9))
        stamp(time.time_ns())
        return [stamp]
    if kind == HEADER_TYPE and value == "auto":
        return _set_message_field(getattr(msg, name), "stamp", TIME_TYPE, "now", where)
    return set_message_fields(getattr(msg, name), value, f"{where}.")


def _coerce(kind: str, value):
    if isinstance(value, list):
        return [_coerce(kind, item) for item in value]
    if kind in _FLOAT_TYPES and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if kind in _BYTE_TYPES and isinstance(value, int) and not isinstance(value, bool):
        return bytes([value])
    return value


def _assign(msg, name: str, value, where: str) -> None:
    try:
        setattr(msg, name, value)
    except (AssertionError, TypeError, ValueError) as err:
        raise ValueError(f"field '{where}': {err or 'wrong type for ' + repr(value)}") from None
