"""The names the report gives controllers and faults, which are also the keys its numbers
are grouped by: a fault class (a scenario without its components and onsets) is what a
row of the faults section compares across tanks, a scenario's kinds what a row of the
diagnosis section does, its family what a row of the scoreboard does.

Names only, from strings: anything in ``analysis`` may import this, and it imports
nothing of ``analysis``.
"""
from __future__ import annotations

import shlex
from pathlib import Path

from c130_fuel_sim import faults

LABELS = {"none": "none (all closed)", "all_open": "all_open", "random": "random",
          "mpc": "MPC", "offline_rl": "offline RL", "online_rl": "online RL",
          "neural_rl": "neural RL", "mpc + estimator": "MPC + estimator"}


def controller_label(kind: str) -> str:
    """A controller (or an arm: ``mpc + estimator``) as the report names it; a plugin's
    or a user's controller by its own name."""
    return LABELS.get(kind, kind)


def command_name(command: str) -> str:
    """What a user's command runs, as a label can hold it: the name of the last file it
    names (``python3 examples/tutorial_diagnoser.py``: ``tutorial_diagnoser.py``), else
    the command itself (``ros2 run my_pkg my_node``)."""
    words = shlex.split(command)
    files = [w for w in words if "/" in w or w.endswith(".py")]
    return Path(files[-1]).name if files else " ".join(words)


def told_words(detection_delay: int, diagnosed_fault: int | str) -> str:
    """What a late or wrong diagnosis told a controller (``delay 5, neighbour blamed``;
    '' for the truth on time)."""
    what = {-1: "", -2: "neighbour blamed", "nominal": "default magnitudes"}.get(
        diagnosed_fault, f"told {diagnosed_fault}")
    return ", ".join(filter(None, [f"delay {detection_delay}" if detection_delay else "",
                                   what]))


def fault_class(scenario: str) -> str:
    """A scenario without its components and onsets (``leak F=4 + valve_stuck_closed``)."""
    parts = [" ".join([f.kind] + [w for w in str(f).split()[2:] if not w.startswith("onset=")])
             for f in faults.parse(scenario).faults]
    return " + ".join(parts) or "none"


def sensor_twin(label: str) -> str:
    """A fault class without its sensor faults (``none`` for a sensor fault alone): what
    a sensor fault's cost is measured against."""
    kept = [part for part in label.split(" + ") if not part.startswith("sensor_")]
    return " + ".join(kept) or "none"


def kinds_of(scenario: str) -> str:
    """A scenario's kinds alone (``leak + sensor_stuck``)."""
    return " + ".join(faults.parse(scenario).kinds) or "none"


#: The scoreboard's fault families, in its order: every scenario is in exactly one.
FAMILIES = ("no fault", "leaks", "pumps", "valves", "sensors", "double faults",
            "growing faults")
#: The family of a single abrupt fault, by the part of its component it strikes
#: (``faults.Kind.part``): a pump's failure and its degradation are both pumps.
FAMILY_OF_PART = {"tank": "leaks", "pump": "pumps", "valve": "valves", "sensor": "sensors"}


def growing(scenario: str) -> bool:
    """Whether any fault of a scenario grows: a ``ramp=T`` above 0 (model.md, "Wear").
    Read from the string, as trials.csv's ``fault`` holds it (the canonical form names a
    ramp only where it is not 0), so a campaign of faults that grow is scored as such
    whichever version of the plant parses them."""
    return any(word.startswith("ramp=") and float(word.removeprefix("ramp=")) > 0
               for word in scenario.split())


def ramp_of(scenario: str) -> float:
    """The longest ramp of a scenario's faults (0: every one strikes at once), read from
    the string as ``growing`` reads it."""
    return max((float(word.removeprefix("ramp=")) for word in scenario.split()
                if word.startswith("ramp=")), default=0.0)


def abrupt_twin(scenario: str) -> str:
    """The scenario with every fault striking at once at its full size: what a growing
    fault is compared with (``leak T1 ramp=10``: ``leak T1``). Canonical in, canonical out:
    the canonical form writes a ramp last and only where it is not 0."""
    return " ".join(word for word in scenario.split() if not word.startswith("ramp="))


def fault_family(scenario: str) -> str:
    """The scoreboard's family of a scenario (``FAMILIES``): a fault that grows makes it
    a growing fault whatever else it holds, two or more abrupt faults a double fault, a
    single abrupt one the family of the part it strikes."""
    if growing(scenario):
        return "growing faults"
    found = faults.parse(scenario).faults
    if not found:
        return "no fault"
    if len(found) > 1:
        return "double faults"
    return FAMILY_OF_PART[found[0].spec.part]
