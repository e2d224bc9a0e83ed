"""What ``--help`` says, with no ROS in it: a tool's summary from its docstring, and a
node's parameters from its table (the table it declares from, so the help cannot drift).

A tool's docstring opens with a paragraph that says what it does in a sentence (or two);
``--help`` prints that paragraph. Taking the docstring's first *line* instead cut
multi-line sentences short ("... serving its").
"""
from __future__ import annotations

import textwrap

from .parameters import Param


def summary(doc: str | None) -> str:
    """The first paragraph of ``doc`` on one line, without reST's double backticks."""
    paragraph = (doc or "").strip().split("\n\n")[0]
    return " ".join(paragraph.split()).replace("``", "")


def value_text(value) -> str:
    """A default as a reader writes it: strings bare (``''`` when empty), lists by item."""
    if isinstance(value, str):
        return value if value else "''"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(value_text(item) for item in value) + "]"
    return repr(value)


def node_help(prog: str, about: str, table: tuple[Param, ...], width: int = 88) -> str:
    """A node's ``--help``: usage, what it does, and each parameter with its default, what
    it may be and what it means (``ros2 param describe`` shows the same descriptors)."""
    lines = [f"usage: {prog} [--ros-args [-p NAME:=VALUE ...] [--params-file FILE]]", "",
             *textwrap.wrap(about, width), ""]
    if not table:
        lines.append("parameters: none of its own (use_sim_time and the QoS overrides, as "
                     "every node)")
        return "\n".join(lines) + "\n"
    lines.append("parameters (-p NAME:=VALUE; each with its default):")
    for param in table:
        lines.append(f"  {param.name} = {value_text(param.default)}")
        lines += textwrap.wrap(f"{param.description}; {param.allowed()}", width,
                               initial_indent=" " * 6, subsequent_indent=" " * 6)
    return "\n".join(lines) + "\n"
