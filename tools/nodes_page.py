#!/usr/bin/env python3
"""Write the parameter tables of docs/nodes.md from the tables the nodes declare from.

    source ros2_ws/setup.bash && python tools/nodes_page.py [--check]

The page is prose with generated regions, each between ``<!-- BEGIN generated: NAME -->``
and ``<!-- END generated: NAME -->``; this rewrites every region from the table NAME
(``TABLES``) and leaves the prose alone. With ``--check`` it writes nothing and exits 1
when the page is stale (``tests/test_docs.py`` runs the same check). The tables are
imported from the installed workspace, without ROS: every one lives in a ROS-free module.
"""
from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from pathlib import Path

from c130_bringup.bags.writer import RECORDER
from c130_bringup.live import server
from c130_fuel_sim import parameters
from c130_fuel_sim.helptext import value_text
from c130_fuel_sim.parameters import Param
from c130_ftc_controllers import registry
from c130_ftc_controllers.diagnoser import DIAGNOSER
from c130_ftc_controllers.estimator import ESTIMATOR
from c130_ftc_controllers.prognoser import PROGNOSER

PAGE = Path(__file__).resolve().parent.parent / "docs" / "nodes.md"
REGION = re.compile(r"(<!-- BEGIN generated: (?P<name>[\w-]+) -->\n)(?P<body>.*?)"
                    r"(<!-- END generated: (?P=name) -->)", re.S)
#: The controllers the page describes: the built-in ones (an installed plugin is the
#: plugin's to document, and must not make the page stale).
KINDS = tuple(registry.BUILT_IN)


def cell(text: str) -> str:
    return text.replace("|", "\\|")


def table(rows: tuple[Param, ...]) -> str:
    lines = ["| parameter | default | allowed | meaning |", "|---|---|---|---|"]
    lines += [f"| `{p.name}` | `{cell(value_text(p.default))}` | {cell(p.allowed())} | "
              f"{cell(p.description)} |" for p in rows]
    return "\n".join(lines) + "\n"


def controllers() -> str:
    """Every built-in controller: what it is and the parameters of its own."""
    lines = ["| controller | what it does | its own parameters |", "|---|---|---|"]
    for kind in KINDS:
        spec = registry.BUILT_IN[kind]
        own = ", ".join(f"`{p.name}`" for p in spec.params) or "none"
        lines.append(f"| `{kind}` | {cell(spec.summary)} | {own} |")
    return "\n".join(lines) + "\n"


def controller_parameters() -> str:
    """The controllers' own parameters side by side, one column of defaults per controller
    that has any (the paper's Table 1 for mpc, offline_rl and online_rl)."""
    kinds = [kind for kind in KINDS if registry.BUILT_IN[kind].params]
    names: dict[str, dict[str, Param]] = {}
    for kind in kinds:
        for param in registry.BUILT_IN[kind].params:
            names.setdefault(param.name, {})[kind] = param
    lines = ["| parameter | " + " | ".join(kinds) + " | allowed | meaning |",
             "|---|" + "---|" * len(kinds) + "---|---|"]
    for name, by_kind in names.items():
        defaults = [f"`{cell(value_text(by_kind[k].default))}`" if k in by_kind else ""
                    for k in kinds]
        allowed = {p.allowed() for p in by_kind.values()}
        meanings = {p.description for p in by_kind.values()}
        meaning = (next(iter(meanings)) if len(meanings) == 1 else
                   "; ".join(f"{k}: {p.description}" for k, p in by_kind.items()))
        allowed_text = (next(iter(allowed)) if len(allowed) == 1 else
                        "; ".join(f"{k}: {p.allowed()}" for k, p in by_kind.items()))
        lines.append(f"| `{name}` | " + " | ".join(defaults)
                     + f" | {cell(allowed_text)} | {cell(meaning)} |")
    return "\n".join(lines) + "\n"


TABLES: dict[str, Callable[[], str]] = {
    "plant": lambda: table(parameters.PLANT),
    "fault_injector": lambda: table(parameters.FAULT_INJECTOR),
    "controllers": controllers,
    "controllers-common": lambda: table(registry.COMMON),
    "controllers-own": controller_parameters,
    "estimator": lambda: table(ESTIMATOR),
    "diagnoser": lambda: table(DIAGNOSER),
    "prognoser": lambda: table(PROGNOSER),
    "recorder": lambda: table(RECORDER),
    "live": lambda: table(server.PARAMETERS),
}


def render(text: str) -> str:
    """``text`` with every generated region rewritten. ValueError for a region of a table
    that does not exist, or a table that has no region."""
    found = [m["name"] for m in REGION.finditer(text)]
    unknown = sorted(set(found) - set(TABLES))
    missing = sorted(set(TABLES) - set(found))
    if unknown or missing:
        raise ValueError(f"docs/nodes.md: regions of unknown tables {unknown}, "
                         f"tables without a region {missing}")
    return REGION.sub(lambda m: m[1] + TABLES[m["name"]]() + m[4], text)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="nodes_page", description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if the page is stale")
    parser.add_argument("--page", type=Path, default=PAGE, help="the page (docs/nodes.md)")
    args = parser.parse_args(argv)
    text = args.page.read_text()
    fresh = render(text)
    if args.check:
        if fresh != text:
            print(f"{args.page} is stale: run python tools/nodes_page.py", file=sys.stderr)
            return 1
        return 0
    if fresh != text:
        args.page.write_text(fresh)
        print(f"wrote {args.page}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
