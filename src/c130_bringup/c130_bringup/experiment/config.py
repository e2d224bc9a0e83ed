"""An experiment as a config file: conditions to compare, trials per condition, seeds
and the fault set. Every mistake in the file is one ConfigError naming its place
(``paper.yaml:14: conditions[3].controller: ...``).

    trials: 30              # per condition (a condition may override it)
    seed: 0                 # master seed
    faults: [0, 1, 2, "pump_failure T1", "leak T2 F=16 onset=5"]   # paper numbers, scenarios
    fault_draw: random      # random (per trial) or sequential (in order, cycling)
    conditions:
      - {controller: mpc, noise: 0.05, noise_mode: sensor, density: 0.5}
      - {controller: online_rl, noise: 0.0, density: 0.2, epsilon: 0.2, trials: 10}
      - {controller: mpc, dt: 0.5}   # dt (plant_dt): the plant's substep, the models' too
      - {controller: mpc, plant_dt: 0.25, control_period: 1, command_delay: 0.5}   # time.md
      - {controller: mpc, noise: 0.1, estimator: kalman}   # MPC acts on the filter's estimate
      - {controller: mpc, diagnosed_fault: nominal}   # told the faults, not their magnitudes
      - {controller: mpc, diagnosis: diagnoser}       # told what a diagnoser finds
      - {controller: mpc, diagnosis: diagnoser, diagnosis_wait: true}   # on this step's word

Every condition of a campaign sees the same seeds, so the same fault sequence and the same
plant noise draws (common random numbers): differences between conditions are the
controllers', not the luck of the draw.
"""
from __future__ import annotations

import math
import re
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import yaml

from c130_bringup.experiment.conditions import (
    COMMAND_FIELDS,
    CONDITION_FIELDS,
    CONDITION_SET,
    DIAGNOSES,
    ESTIMATORS,
    FAULT_DRAWS,
    PAPER_FAULTS,
    TOP_FIELDS,
    Condition,
    TimeError,
    condition_time,
)
from c130_bringup.experiment.identity import condition_identity
from c130_fuel_sim import faults as fault_strings
from c130_fuel_sim.parameters import PLANT
from c130_fuel_sim.plant import NOISE_MODES
from c130_fuel_sim.scenarios import NOMINAL_DIAGNOSIS, TRUE_DIAGNOSIS, FaultDraw, diagnosis_rule
from c130_ftc_controllers import registry

PLANT_RATE = next(p for p in PLANT if p.name == "rate")
PLANT_MODES = next(p for p in PLANT if p.name == "mode").choices


class ConfigError(ValueError):
    """A campaign file that cannot be run; the message names the place."""


@dataclass(frozen=True)
class Campaign:
    conditions: tuple[Condition, ...]
    seed: int = 0
    faults: tuple[str, ...] = PAPER_FAULTS
    """The scenarios the trials draw from, canonical."""
    fault_draw: str = "random"
    source: str = ""

    def identity(self, condition: Condition, transport: str = "dds") -> dict:
        return condition_identity(condition, self.seed, self.faults, self.fault_draw,
                                  transport=transport)

    def trial_faults(self, trials: int) -> list[str]:
        """The scenario of each trial of a condition, as its graph's fault injector draws
        them."""
        draw = FaultDraw(self.fault_draw, 0, self.faults, self.seed)
        return [str(draw.next()) for _ in range(trials)]


def _lines(node: yaml.Node, path: tuple[str | int, ...] = ()) -> dict[tuple[str | int, ...], int]:
    """{key path: line} for every key and item of a composed YAML document."""
    found = {path: node.start_mark.line + 1}
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            found.update(_lines(value, path + (key.value,)))
            found[path + (key.value,)] = key.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            found.update(_lines(item, path + (i,)))
    return found


LABEL = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


class _Document:
    """A campaign file being read: its values, and a ConfigError for any of them that
    names its place (``paper.yaml:14: conditions[3].controller: ...``)."""

    def __init__(self, path: Path):
        self.path = path
        try:
            text = path.read_text()
            self.values = yaml.safe_load(text)
            node = yaml.compose(text)  # None for an empty document
            self.lines = _lines(node) if node is not None else {}
        except OSError as err:
            raise ConfigError(f"{path}: cannot read it ({err.strerror})") from None
        except yaml.YAMLError as err:
            mark = getattr(err, "problem_mark", None)
            where = f":{mark.line + 1}" if mark else ""
            raise ConfigError(f"{path}{where}: not valid YAML "
                              f"({getattr(err, 'problem', err)})") from None

    def fail(self, where: tuple, message: str) -> NoReturn:
        label = "".join(f"[{p}]" if isinstance(p, int) else (f".{p}" if i else p)
                        for i, p in enumerate(where)) or "(top level)"
        line = next((self.lines[where[:n]] for n in range(len(where), -1, -1)
                     if where[:n] in self.lines), 1)
        raise ConfigError(f"{self.path}:{line}: {label}: {message}")

    def number(self, value: Any, where: tuple, low: float, high: float,
               integral: bool = False) -> float:
        kinds = (int,) if integral else (int, float)
        if isinstance(value, bool) or not isinstance(value, kinds):
            self.fail(where, f"{value!r} is not {'a whole number' if integral else 'a number'}")
        if not low <= value <= high:
            self.fail(where, f"{value!r} is outside [{low}, {high}]")
        return value

    def command_line(self, value: Any, where: tuple) -> str:
        if not isinstance(value, str) or not value.strip():
            self.fail(where, "must be the command line that starts the node")
        try:
            shlex.split(value)
        except ValueError as err:
            self.fail(where, f"cannot be split into words ({err})")
        return value


def _faults(doc: _Document) -> list[str]:
    """The campaign's faults, each canonical."""
    found = doc.values.get("faults", list(PAPER_FAULTS))
    if not isinstance(found, list) or not found:
        doc.fail(("faults",), "must be a non-empty list of faults: paper numbers 0-6 or "
                 "scenario strings such as 'pump_failure T1'")
    canonical = []
    for i, fault in enumerate(found):
        try:
            canonical.append(fault_strings.canonical(fault))
        except fault_strings.FaultError as err:
            doc.fail(("faults", i), str(err))
    return canonical


def _diagnosis_context(doc: _Document, entry: dict, at: tuple) -> dict:
    """What surrounds the controller in a condition: who diagnoses, and the estimator."""
    try:
        rule = diagnosis_rule(entry.get("diagnosed_fault", TRUE_DIAGNOSIS))
    except ValueError as err:
        doc.fail(at + ("diagnosed_fault",), f"{err}; or -1 (the truth), -2 (the neighbouring "
                 f"components), {NOMINAL_DIAGNOSIS} (the default magnitudes)")
    context = {"detection_delay": doc.number(entry.get("detection_delay", 0),
                                             at + ("detection_delay",), 0, 100_000, True),
               "diagnosed_fault": rule, "estimator": entry.get("estimator", "none"),
               "diagnosis": entry.get("diagnosis", "oracle"),
               "diagnoser_command": entry.get("diagnoser_command", "")}
    if context["estimator"] not in ESTIMATORS:
        doc.fail(at + ("estimator",), f"{context['estimator']!r} is not one of "
                 f"{', '.join(ESTIMATORS)}")
    if context["diagnosis"] not in DIAGNOSES:
        doc.fail(at + ("diagnosis",), f"{context['diagnosis']!r} is not one of "
                 f"{', '.join(DIAGNOSES)}")
    if context["diagnosis"] != "oracle":
        for key in ("detection_delay", "diagnosed_fault"):
            if key in entry:
                doc.fail(at + (key,), f"is the oracle's (diagnosis: oracle); with diagnosis: "
                         f"{context['diagnosis']} nobody applies it")
    if "diagnoser_command" in entry:
        if context["diagnosis"] != "diagnoser":
            doc.fail(at + ("diagnoser_command",), "needs diagnosis: diagnoser")
        doc.command_line(context["diagnoser_command"], at + ("diagnoser_command",))
    context["diagnosis_wait"] = entry.get("diagnosis_wait", False)
    if not isinstance(context["diagnosis_wait"], bool):
        doc.fail(at + ("diagnosis_wait",), f"{context['diagnosis_wait']!r} is not true or false")
    if context["diagnosis_wait"] and context["diagnosis"] != "diagnoser":
        doc.fail(at + ("diagnosis_wait",), "needs diagnosis: diagnoser (an oracle's diagnosis "
                 "is known from the trial's start: no verdict to wait for)")
    return context | _prognosis_context(doc, entry, at)


def _prognosis_context(doc: _Document, entry: dict, at: tuple) -> dict:
    """Who predicts: ``prognoser: ours`` (a twin of our controller: not of a node of the
    user's), or a node of the user's by ``prognoser_command``."""
    prognoser = entry.get("prognoser", "none")
    if prognoser not in ("none", "ours"):
        doc.fail(at + ("prognoser",), f"{prognoser!r} is not one of none, ours (a "
                 "prognoser of your own: prognoser_command)")
    if "prognoser_command" in entry:
        if "prognoser" in entry:
            doc.fail(at + ("prognoser",), "give prognoser or prognoser_command, not both")
        return {"prognoser": "user", "prognoser_command": doc.command_line(
            entry["prognoser_command"], at + ("prognoser_command",))}
    if prognoser == "ours" and "command" in entry:
        doc.fail(at + ("prognoser",), "ours predicts under a twin of our controller; a "
                 "node of your own (command) has none: use prognoser_command")
    return {"prognoser": prognoser, "prognoser_command": ""}


def _command_condition(doc: _Document, index: int, entry: dict, at: tuple,
                       common: dict) -> Condition:
    """A condition whose controller is a node of the user's, started by ``command``."""
    for key in entry:
        if key not in COMMAND_FIELDS:
            doc.fail(at + (key,), f"a condition with 'command' takes only "
                     f"{', '.join(COMMAND_FIELDS)} (its node has parameters of its own)")
    command = doc.command_line(entry["command"], at + ("command",))
    label = entry.get("label", "external")
    if not isinstance(label, str) or not LABEL.fullmatch(label):
        doc.fail(at + ("label",), f"{label!r} is not a name (letters, digits, _)")
    if label in registry.controllers():
        doc.fail(at + ("label",), f"{label!r} is the name of a controller: choose another "
                 "label so the reports keep them apart")
    return Condition(index, label, density=1.0, command=command, **common)


def _controller_params(doc: _Document, kind: str, entry: dict, at: tuple) -> dict:
    """A controller's further parameters the condition sets, each checked against its
    table."""
    defaults, params = registry.defaults(kind), {}
    for key, value in entry.items():
        if key in CONDITION_FIELDS:
            continue
        if key not in defaults or key in CONDITION_SET:
            doc.fail(at + (key,), f"{kind} has no parameter {key!r} (it has "
                     f"{', '.join(sorted(set(defaults) - CONDITION_SET))})")
        expected = type(defaults[key])
        if expected is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not expected:
            doc.fail(at + (key,), f"{value!r} is not a {expected.__name__}")
        try:
            registry.param(kind, key).check(value)
        except ValueError as err:
            doc.fail(at + (key,), str(err).replace("parameter ", "", 1))
        params[key] = value
    return params


def _controller_condition(doc: _Document, index: int, entry: dict, at: tuple,
                          common: dict) -> Condition:
    """A condition of one of our controllers (or a plugin's), with its parameters."""
    if "controller" not in entry:
        doc.fail(at, "missing 'controller' (or 'command', for a node of your own)")
    kind = entry["controller"]
    try:
        registry.spec(kind)
    except registry.UnknownController as err:
        doc.fail(at + ("controller",), str(err))
    defaults = registry.defaults(kind)
    density = doc.number(entry.get("density", defaults.get("density", 1.0)),
                         at + ("density",), 0.01, 1.0)
    if density != 1.0 and "density" not in defaults:
        doc.fail(at + ("density",), f"{kind} samples no fraction of its actions: density "
                 "must be 1")
    params = _controller_params(doc, kind, entry, at)
    condition = Condition(index, kind, density=float(density),
                          params=tuple(sorted(params.items())), **common)
    try:
        registry.build(kind, **condition.controller_params())
    except ValueError as err:
        doc.fail(at, f"the parameters do not fit together: {err}")
    return condition


def _time_fields(doc: _Document, entry: dict, at: tuple, process_noise: float) -> dict:
    """A condition's time (``condition_time``), each mistake refused at its key."""
    if "dt" in entry and "plant_dt" in entry:
        doc.fail(at + ("plant_dt",), "dt is plant_dt's older name: give one of them")
    dt_key = "plant_dt" if "plant_dt" in entry else "dt"
    values = {"plant_dt": entry.get(dt_key, 1.0), "control_period": entry.get(
        "control_period", 0.0), "command_delay": entry.get("command_delay", 0.0),
        "compute_scale": entry.get("compute_scale", 0.0)}
    keys = {"plant_dt": dt_key}
    for key, value in values.items():
        values[key] = doc.number(value, at + (keys.get(key, key),), -math.inf, math.inf)
    try:
        time = condition_time(**values, own_command="command" in entry,
                              process_noise=bool(process_noise))
    except TimeError as err:
        doc.fail(at + (keys.get(err.key, err.key),), err.message)
    return time | {"rate": _realtime_rate(doc, entry, at)}


def _realtime_rate(doc: _Document, entry: dict, at: tuple) -> float:
    """``mode: realtime`` at ``rate`` (simulated seconds a wall second, the plant's
    default when not given): the condition's rate; 0 in lockstep."""
    assert PLANT_MODES is not None and PLANT_RATE.bounds is not None  # the plant's table has both
    mode = entry.get("mode", "lockstep")
    if mode not in PLANT_MODES:
        doc.fail(at + ("mode",), f"{mode!r} is not one of {', '.join(PLANT_MODES)}")
    if mode == "lockstep":
        if "rate" in entry:
            doc.fail(at + ("rate",), "a rate is realtime's: set mode: realtime too")
        return 0.0
    return float(doc.number(entry.get("rate", PLANT_RATE.default), at + ("rate",),
                            *PLANT_RATE.bounds))


def _condition(doc: _Document, index: int, entry: Any, trials: int) -> Condition:
    at = ("conditions", index)
    if not isinstance(entry, dict):
        doc.fail(at, "a condition must be a mapping with 'controller' or 'command'")
    noise = float(doc.number(entry.get("noise", 0.0), at + ("noise",), 0.0, 1.0))
    noise_mode = entry.get("noise_mode", "sensor")
    if noise_mode not in NOISE_MODES:
        doc.fail(at + ("noise_mode",), f"{noise_mode!r} is not one of {', '.join(NOISE_MODES)}")
    common = {"noise": noise, "noise_mode": noise_mode,
              **_time_fields(doc, entry, at, noise if noise_mode == "process" else 0.0),
              "trials": int(doc.number(entry.get("trials", trials), at + ("trials",), 1,
                                       100_000, integral=True)),
              **_diagnosis_context(doc, entry, at)}
    if "command" in entry:
        return _command_condition(doc, index, entry, at, common)
    return _controller_condition(doc, index, entry, at, common)


def load_campaign(path: str | Path) -> Campaign:
    """The campaign of a config file; ConfigError naming the place of its first mistake."""
    doc = _Document(Path(path))
    if not isinstance(doc.values, dict):
        doc.fail((), "the file must be a mapping with the keys " + ", ".join(TOP_FIELDS))
    for key in doc.values:
        if key not in TOP_FIELDS:
            doc.fail((key,), f"unknown key (the keys are {', '.join(TOP_FIELDS)})")
    if "conditions" not in doc.values:
        doc.fail((), "missing 'conditions'")
    trials = int(doc.number(doc.values.get("trials", 30), ("trials",), 1, 100_000,
                            integral=True))
    seed = int(doc.number(doc.values.get("seed", 0), ("seed",), 0, 2**31 - 1, integral=True))
    faults = _faults(doc)
    fault_draw = doc.values.get("fault_draw", "random")
    if fault_draw not in FAULT_DRAWS:
        doc.fail(("fault_draw",), f"{fault_draw!r} is not one of {', '.join(FAULT_DRAWS)}")
    entries = doc.values["conditions"]
    if not isinstance(entries, list) or not entries:
        doc.fail(("conditions",), "must be a non-empty list of conditions")
    conditions = tuple(_condition(doc, index, entry, trials)
                       for index, entry in enumerate(entries))
    return Campaign(conditions, seed, tuple(faults), fault_draw, str(doc.path))
