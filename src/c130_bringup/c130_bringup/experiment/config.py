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
      - {controller: mpc, dt: 0.5}   # dt: the plant's and the controller's, always both
      - {controller: mpc, noise: 0.1, estimator: kalman}   # MPC acts on the filter's estimate
      - {controller: mpc, diagnosed_fault: nominal}   # told the faults, not their magnitudes
      - {controller: mpc, diagnosis: diagnoser}       # told what a diagnoser finds

Every condition of a campaign sees the same seeds, so the same fault sequence and the same
plant noise draws (common random numbers): differences between conditions are the
controllers', not the luck of the draw.
"""
from __future__ import annotations

import hashlib
import json
import re
import shlex
from dataclasses import dataclass, replace
from pathlib import Path

import yaml

from c130_bringup.experiment.version import project_version
from c130_fuel_sim import faults as fault_strings, parameters, protocol
from c130_fuel_sim.plant import NOISE_MODES
from c130_fuel_sim.scenarios import (
    NEIGHBOUR_DIAGNOSIS,
    NOMINAL_DIAGNOSIS,
    TRUE_DIAGNOSIS,
    FaultDraw,
    diagnosis_rule,
)
from c130_ftc_controllers import registry
from c130_ftc_controllers.diagnoser import DIAGNOSER
from c130_ftc_controllers.estimator import ESTIMATOR

FAULT_DRAWS = ("random", "sequential")
#: Controller parameters a condition sets through its own fields, for every node at once.
CONDITION_SET = {"noise_sigma", "noise_mode", "dt", "measurement_topic"}
#: What may stand between the sensors and the controller: ``kalman`` starts the estimator
#: node (tuned to the condition's noise) and points the controller at its estimates.
ESTIMATORS = ("none", "kalman")
#: Who tells the controllers the fault: the fault injector's ``oracle`` (the truth, or what
#: ``diagnosed_fault`` and ``detection_delay`` make of it), a ``diagnoser`` node that finds
#: it in the data (ours, or a user's by ``diagnoser_command``), or ``none`` (nobody: the
#: no-FDI arm, told no fault).
DIAGNOSES = ("oracle", "diagnoser", "none")
#: What the diagnosis does in a condition (for every kind of controller).
DIAGNOSIS_FIELDS = ("detection_delay", "diagnosed_fault", "diagnosis", "diagnoser_command")
CONDITION_FIELDS = ("controller", "noise", "noise_mode", "density", "dt", "trials", "estimator",
                    *DIAGNOSIS_FIELDS)
#: What a condition with ``command`` may hold: its node takes none of our parameters (with
#: an estimator, /fuel/estimated_levels is there for it to read).
COMMAND_FIELDS = ("command", "label", "noise", "noise_mode", "dt", "trials", "estimator",
                  *DIAGNOSIS_FIELDS)
#: Wall seconds the plant waits for a command in a campaign before it holds the valves.
COMMAND_TIMEOUT = 10.0
TOP_FIELDS = ("trials", "seed", "faults", "fault_draw", "conditions")


class ConfigError(ValueError):
    """A campaign file that cannot be run; the message names the place."""


def _name_part(value) -> str:
    """A parameter value as a directory name can hold it (a file: its name alone)."""
    if isinstance(value, float):
        return f"{value:g}"
    text = Path(value).name if isinstance(value, str) and "/" in value else str(value)
    return re.sub(r"[^A-Za-z0-9.+-]+", "-", text)


@dataclass(frozen=True)
class Condition:
    index: int
    controller: str
    noise: float = 0.0
    noise_mode: str = "sensor"
    density: float = 1.0
    trials: int = 30
    params: tuple[tuple[str, object], ...] = ()
    """Further controller parameters by their ROS names, sorted."""
    dt: float = 1.0
    """Simulated seconds per step, for the plant and the controller's model alike."""
    command: str = ""
    """The shell-style command that starts the controller: any node that speaks the topic
    contract (``controller`` is then its label). Empty: the named controller."""
    detection_delay: int = 0
    """Steps from each fault's onset to the diagnosis reaching the controller."""
    diagnosed_fault: int | str = TRUE_DIAGNOSIS
    """What the diagnosis names (``scenarios.diagnosis_rule``): -1 the truth, -2 its
    neighbour's, ``nominal`` its default magnitudes, a paper number 0-6 or a canonical
    scenario string: this one."""
    estimator: str = "none"
    """``ESTIMATORS``: what the controller's measurements go through first."""
    diagnosis: str = "oracle"
    """``DIAGNOSES``: who tells the controllers the fault."""
    diagnoser_command: str = ""
    """The shell-style command that starts a diagnoser node of the user's (with
    ``diagnosis: diagnoser``); empty: ours."""

    @property
    def external(self) -> bool:
        return bool(self.command)

    @property
    def name(self) -> str:
        extra = "".join(f"_{key}{_name_part(value)}" for key, value in self.params)
        step = f"_dt{self.dt:g}" if self.dt != 1.0 else ""
        step += f"_delay{self.detection_delay}" if self.detection_delay else ""
        step += {TRUE_DIAGNOSIS: "", NEIGHBOUR_DIAGNOSIS: "_diagnosedneighbour"}.get(
            self.diagnosed_fault, f"_diagnosed{_name_part(self.diagnosed_fault)}")
        step += {"oracle": "", "none": "_nodiagnosis"}.get(
            self.diagnosis, "_userdiagnoser" if self.diagnoser_command else "_diagnoser")
        step += f"_{self.estimator}" if self.estimator != "none" else ""
        return (f"{self.index:02d}_{self.controller}_sigma{self.noise:g}_{self.noise_mode}"
                f"_rho{self.density:g}{step}{extra}")

    def controller_params(self) -> dict:
        """What the controller node is started with (the noise: for a process-noise
        look-ahead; the density: for the controllers that have one; the plant's dt). An
        external node takes its own parameters, none of ours."""
        if self.external:
            return {}
        values = {"noise_sigma": self.noise, "noise_mode": self.noise_mode, "dt": self.dt,
                  **dict(self.params)}
        if self.estimator != "none":
            values["measurement_topic"] = protocol.ESTIMATED_LEVELS
        if "density" in registry.defaults(self.controller):
            values["density"] = self.density
        return values

    def node_parameters(self, seed: int, faults, fault_draw: str,
                        command_timeout: float = COMMAND_TIMEOUT) -> dict[str, dict]:
        """What each node of the condition's graph is started with, by node name."""
        nodes = {
            "plant": {"mode": "lockstep", "autostart": False, "seed": seed, "dt": self.dt,
                      "command_timeout": command_timeout, "noise_sigma": self.noise,
                      "noise_mode": self.noise_mode, "run": self.name},
            "fault_injector": {"draw": fault_draw, "faults": list(faults), "seed": seed,
                               "detection_delay": self.detection_delay,
                               "diagnosed_fault": diagnosis_parameter(
                                   "none" if self.diagnosis == "none" else self.diagnosed_fault),
                               "announce_diagnosis": self.diagnosis != "diagnoser"},
        }
        if self.estimator != "none":
            nodes["estimator"] = self.estimator_params()
        if self.diagnosis == "diagnoser" and not self.diagnoser_command:
            nodes["diagnoser"] = self.diagnoser_params()
        if not self.external:
            nodes[self.controller] = {"seed": seed, **self.controller_params()}
        return nodes

    def estimator_params(self) -> dict:
        """The filter tuned to the condition's noise, as its designer would tune it to the
        sensors' and the airframe's specification."""
        sensor = self.noise if self.noise_mode == "sensor" else 0.0
        return {"sensor_noise_sigma": sensor, "process_noise_sigma": self.noise - sensor}

    def diagnoser_params(self) -> dict:
        """Our diagnoser told the condition's sensor noise (its designer knows the
        sensors' specification), nothing of the fault."""
        return {"sensor_noise_sigma": self.noise if self.noise_mode == "sensor" else 0.0}

    def describe(self) -> dict:
        """The condition's fields, as trials.csv and the bags' custom_data carry them."""
        values = ({} if self.external else registry.defaults(self.controller)) \
            | self.controller_params()
        return {"condition": self.name, "controller": self.controller, "noise": self.noise,
                "noise_mode": self.noise_mode, "density": self.density,
                "dt": self.dt, "epsilon": values.get("epsilon", ""),
                "horizon": values.get("horizon", ""), "command": self.command,
                "detection_delay": self.detection_delay, "diagnosed_fault": self.diagnosed_fault,
                "estimator": self.estimator, "diagnosis": self.diagnosis,
                "diagnoser_command": self.diagnoser_command,
                **{key: value for key, value in self.params}}


def diagnosis_parameter(rule) -> str:
    """The fault injector's ``diagnosed_fault`` value for a condition's."""
    return {TRUE_DIAGNOSIS: "truth", NEIGHBOUR_DIAGNOSIS: "neighbour"}.get(rule, str(rule))


#: A campaign's faults when it names none: the paper's seven.
PAPER_FAULTS = tuple(fault_strings.canonical(n) for n in range(7))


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
        return [draw.next() for _ in range(trials)]


TRANSPORTS = ("dds", "in-process")


def condition_identity(condition: Condition, seed: int, faults, fault_draw: str,
                       command_timeout: float = COMMAND_TIMEOUT, transport: str = "dds") -> dict:
    """Everything a condition's results depend on: every resolved parameter of every node
    (defaults included, so a changed default changes it), the campaign's seed, trials,
    faults and fault draw, the transport that ran it and the project's version. A kept
    result is one whose identity is unchanged."""
    nodes = condition.node_parameters(seed, faults, fault_draw, command_timeout)
    tables = {"plant": parameters.PLANT, "fault_injector": parameters.FAULT_INJECTOR,
              "estimator": ESTIMATOR, "diagnoser": DIAGNOSER}
    if not condition.external:
        tables[condition.controller] = registry.parameters(condition.controller)
    identity = {"condition": condition.name, "controller": condition.controller,
                "trials": condition.trials, "seed": seed, "faults": list(faults),
                "fault_draw": fault_draw, "transport": transport,
                "nodes": {node: parameters.resolve(tables[node], values)
                          for node, values in nodes.items()},
                "version": project_version()}
    if condition.external:
        identity["command"] = condition.command
    if condition.diagnoser_command:
        identity["diagnoser_command"] = condition.diagnoser_command
    # Every argument after the program (python3 my_node.py) and every string parameter
    # (a policy file) that names a file: a changed file is a changed condition.
    words = shlex.split(condition.command)[1:] + shlex.split(condition.diagnoser_command)[1:] + [
        value for value in dict(condition.params).values() if isinstance(value, str)]
    files = {word: hashlib.sha256(Path(word).read_bytes()).hexdigest()
             for word in words if word and Path(word).is_file()}
    if files:
        identity["files"] = files
    return identity


def identity_digest(identity: dict) -> str:
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()


def identity_changes(old: dict | None, new: dict) -> list[str]:
    """What differs between two identities, one phrase per changed field
    ('seed 0 -> 1', 'nodes.mpc.horizon 1 -> 2')."""
    if not old:
        return ["no identity recorded"]

    def flat(value, prefix=""):
        if isinstance(value, dict):
            return {k: v for key, item in value.items()
                    for k, v in flat(item, f"{prefix}{key}.").items()}
        return {prefix[:-1]: value}

    def shown(value) -> str:  # a digest or revision by its first 12 digits, as git does
        text = str(value)
        return text[:12] if re.fullmatch(r"[0-9a-f]{20,}(-dirty)?", text) else text

    before, after = flat(old), flat(new)
    keys = sorted(set(before) | set(after), key=lambda k: (k.count("."), k))  # top level first
    return [f"{key} {shown(before.get(key, '(none)'))} -> {shown(after.get(key, '(none)'))}"
            for key in keys if before.get(key) != after.get(key)]


def _lines(node, path=()):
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


def _command_condition(index, entry, at, fail, noise, noise_mode, dt, trials) -> Condition:
    """A condition whose controller is a node of the user's, started by ``command``."""
    for key in entry:
        if key not in COMMAND_FIELDS:
            fail(at + (key,), f"a condition with 'command' takes only "
                 f"{', '.join(COMMAND_FIELDS)} (its node has parameters of its own)")
    command = entry["command"]
    if not isinstance(command, str) or not command.strip():
        fail(at + ("command",), "must be the command line that starts the node")
    try:
        shlex.split(command)
    except ValueError as err:
        fail(at + ("command",), f"cannot be split into words ({err})")
    label = entry.get("label", "external")
    if not isinstance(label, str) or not LABEL.fullmatch(label):
        fail(at + ("label",), f"{label!r} is not a name (letters, digits, _)")
    if label in registry.controllers():
        fail(at + ("label",), f"{label!r} is the name of a controller: choose another label "
             "so the reports keep them apart")
    return Condition(index, label, noise, noise_mode, 1.0, trials, (), dt, command)


def load_campaign(path) -> Campaign:
    path = Path(path)
    try:
        text = path.read_text()
        document = yaml.safe_load(text)
        lines = _lines(yaml.compose(text)) if document is not None else {}
    except OSError as err:
        raise ConfigError(f"{path}: cannot read it ({err.strerror})") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f":{mark.line + 1}" if mark else ""
        raise ConfigError(f"{path}{where}: not valid YAML ({getattr(err, 'problem', err)})") \
            from None

    def fail(where: tuple, message: str):
        label = "".join(f"[{p}]" if isinstance(p, int) else (f".{p}" if i else p)
                        for i, p in enumerate(where)) or "(top level)"
        line = next((lines[where[:n]] for n in range(len(where), -1, -1) if where[:n] in lines),
                    1)
        raise ConfigError(f"{path}:{line}: {label}: {message}")

    def number(value, where, low, high, integral=False):
        kinds = (int,) if integral else (int, float)
        if isinstance(value, bool) or not isinstance(value, kinds):
            fail(where, f"{value!r} is not {'a whole number' if integral else 'a number'}")
        if not low <= value <= high:
            fail(where, f"{value!r} is outside [{low}, {high}]")
        return value

    if not isinstance(document, dict):
        fail((), "the file must be a mapping with the keys " + ", ".join(TOP_FIELDS))
    for key in document:
        if key not in TOP_FIELDS:
            fail((key,), f"unknown key (the keys are {', '.join(TOP_FIELDS)})")
    if "conditions" not in document:
        fail((), "missing 'conditions'")
    trials = number(document.get("trials", 30), ("trials",), 1, 100_000, integral=True)
    seed = number(document.get("seed", 0), ("seed",), 0, 2**31 - 1, integral=True)
    faults = document.get("faults", list(PAPER_FAULTS))
    if not isinstance(faults, list) or not faults:
        fail(("faults",), "must be a non-empty list of faults: paper numbers 0-6 or "
             "scenario strings such as 'pump_failure T1'")
    for i, fault in enumerate(faults):
        try:
            faults[i] = fault_strings.canonical(fault)
        except fault_strings.FaultError as err:
            fail(("faults", i), str(err))
    fault_draw = document.get("fault_draw", "random")
    if fault_draw not in FAULT_DRAWS:
        fail(("fault_draw",), f"{fault_draw!r} is not one of {', '.join(FAULT_DRAWS)}")
    entries = document["conditions"]
    if not isinstance(entries, list) or not entries:
        fail(("conditions",), "must be a non-empty list of conditions")

    conditions = []
    for index, entry in enumerate(entries):
        at = ("conditions", index)
        if not isinstance(entry, dict):
            fail(at, "a condition must be a mapping with 'controller' or 'command'")
        noise = number(entry.get("noise", 0.0), at + ("noise",), 0.0, 1.0)
        noise_mode = entry.get("noise_mode", "sensor")
        if noise_mode not in NOISE_MODES:
            fail(at + ("noise_mode",), f"{noise_mode!r} is not one of {', '.join(NOISE_MODES)}")
        dt = float(number(entry.get("dt", 1.0), at + ("dt",), *registry.COMMON_DT.bounds))
        count = number(entry.get("trials", trials), at + ("trials",), 1, 100_000, integral=True)
        # what surrounds the controller: the diagnoser and the estimator
        try:
            diagnosis = diagnosis_rule(entry.get("diagnosed_fault", TRUE_DIAGNOSIS))
        except ValueError as err:
            fail(at + ("diagnosed_fault",), f"{err}; or -1 (the truth), -2 (the "
                 f"neighbouring components), {NOMINAL_DIAGNOSIS} (the default magnitudes)")
        context = {"detection_delay": number(entry.get("detection_delay", 0),
                                               at + ("detection_delay",), 0, 100_000, True),
                     "diagnosed_fault": diagnosis,
                     "estimator": entry.get("estimator", "none"),
                     "diagnosis": entry.get("diagnosis", "oracle"),
                     "diagnoser_command": entry.get("diagnoser_command", "")}
        if context["estimator"] not in ESTIMATORS:
            fail(at + ("estimator",), f"{context['estimator']!r} is not one of "
                 f"{', '.join(ESTIMATORS)}")
        if context["diagnosis"] not in DIAGNOSES:
            fail(at + ("diagnosis",), f"{context['diagnosis']!r} is not one of "
                 f"{', '.join(DIAGNOSES)}")
        if context["diagnosis"] != "oracle":
            for key in ("detection_delay", "diagnosed_fault"):
                if key in entry:
                    fail(at + (key,), f"is the oracle's (diagnosis: oracle); with diagnosis: "
                         f"{context['diagnosis']} nobody applies it")
        if "diagnoser_command" in entry:
            command = context["diagnoser_command"]
            if context["diagnosis"] != "diagnoser":
                fail(at + ("diagnoser_command",), "needs diagnosis: diagnoser")
            if not isinstance(command, str) or not command.strip():
                fail(at + ("diagnoser_command",), "must be the command line that starts "
                     "the node")
            try:
                shlex.split(command)
            except ValueError as err:
                fail(at + ("diagnoser_command",), f"cannot be split into words ({err})")
        if "command" in entry:
            conditions.append(replace(_command_condition(
                index, entry, at, fail, float(noise), noise_mode, dt, count), **context))
            continue
        if "controller" not in entry:
            fail(at, "missing 'controller' (or 'command', for a node of your own)")
        kind = entry["controller"]
        try:
            registry.spec(kind)
        except registry.UnknownController as err:
            fail(at + ("controller",), str(err))
        defaults = registry.defaults(kind)
        density = number(entry.get("density", defaults.get("density", 1.0)), at + ("density",),
                         0.01, 1.0)
        if density != 1.0 and "density" not in defaults:
            fail(at + ("density",), f"{kind} samples no fraction of its actions: density "
                 "must be 1")
        params = {}
        for key, value in entry.items():
            if key in CONDITION_FIELDS:
                continue
            if key not in defaults or key in CONDITION_SET:
                fail(at + (key,), f"{kind} has no parameter {key!r} (it has "
                     f"{', '.join(sorted(set(defaults) - CONDITION_SET))})")
            expected = type(defaults[key])
            if expected is float and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            if type(value) is not expected:
                fail(at + (key,), f"{value!r} is not a {expected.__name__}")
            try:
                registry.param(kind, key).check(value)
            except ValueError as err:
                fail(at + (key,), str(err).replace("parameter ", "", 1))
            params[key] = value
        condition = Condition(index, kind, float(noise), noise_mode, float(density), count,
                              tuple(sorted(params.items())), dt, **context)
        try:
            registry.build(kind, **condition.controller_params())
        except ValueError as err:
            fail(at, f"the parameters do not fit together: {err}")
        conditions.append(condition)
    return Campaign(tuple(conditions), seed, tuple(faults), fault_draw, str(path))
