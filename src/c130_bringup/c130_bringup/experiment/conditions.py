"""A planned condition of a campaign, without ROS: what it runs (the controller, the
noise, the estimator, who diagnoses), its name, and the parameters each node of its graph
is started with. ``config`` reads conditions from a campaign file; ``identity`` says what
a condition's results depend on.
"""
from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import yaml

from c130_fuel_sim import faults as fault_strings, protocol
from c130_fuel_sim.plant import substeps_per_period
from c130_fuel_sim.scenarios import NEIGHBOUR_DIAGNOSIS, TRUE_DIAGNOSIS
from c130_ftc_controllers import registry

FAULT_DRAWS = ("random", "sequential")
#: Controller parameters a condition sets through its own fields, for every node at once.
CONDITION_SET = {"noise_sigma", "noise_mode", "dt", "control_period", "measurement_topic",
                 "diagnosis_wait"}
#: What may stand between the sensors and the controller: ``kalman`` starts the estimator
#: node (tuned to the condition's noise) and points the controller at its estimates.
ESTIMATORS = ("none", "kalman")
#: What the diagnosis does in a condition (for every kind of controller).
DIAGNOSIS_FIELDS = ("detection_delay", "diagnosed_fault", "diagnosis", "diagnoser_command")
#: Who predicts what is left of each trial (model.md, "What a prognosis predicts"): nobody
#: (the default), our prognoser node, or a node of the user's by ``prognoser_command``.
PROGNOSIS_FIELDS = ("prognoser", "prognoser_command")
#: A condition's ``prognoser``: ``user`` is what ``prognoser_command`` makes of it.
PROGNOSERS = ("none", "ours", "user")
#: When a condition's time runs other than the paper's (model.md, "Time"): the plant's
#: substep (``dt`` is its older name), the control period, the command delay and the
#: compute charged to each decision.
TIME_FIELDS = ("plant_dt", "control_period", "command_delay", "compute_scale", "mode",
               "rate")
#: Longest control period and command delay a condition may ask for (simulated seconds).
LONGEST_TIME = 3600.0
#: Largest compute scale: a decision of 1 ms then waits 1,000 simulated seconds.
LARGEST_COMPUTE_SCALE = 1e6
CONDITION_FIELDS = ("controller", "noise", "noise_mode", "density", "dt", *TIME_FIELDS,
                    "trials", "estimator",
                    *DIAGNOSIS_FIELDS, "diagnosis_wait", *PROGNOSIS_FIELDS)
#: What a condition with ``command`` may hold: its node takes none of our parameters (with
#: an estimator, /fuel/estimated_levels is there for it to read).
COMMAND_FIELDS = ("command", "label", "noise", "noise_mode", "dt", "plant_dt",
                  "control_period", "command_delay", "mode", "rate", "trials", "estimator",
                  *DIAGNOSIS_FIELDS, *PROGNOSIS_FIELDS)
#: Wall seconds the plant waits for a command in a campaign before it holds the valves.
COMMAND_TIMEOUT = 10.0
TOP_FIELDS = ("trials", "seed", "faults", "fault_draw", "conditions")


class TimeError(ValueError):
    """A condition's time that cannot run; ``key`` is the field at fault."""

    def __init__(self, key: str, message: str):
        super().__init__(f"{key}: {message}")
        self.key, self.message = key, message


def condition_time(plant_dt: float = 1.0, control_period: float = 0.0,
                   command_delay: float = 0.0, compute_scale: float = 0.0, *,
                   own_command: bool = False, process_noise: bool = False) -> dict:
    """A condition's time fields (model.md, "Time") as ``Condition`` takes them, from a
    campaign file and from ``bringup``'s flags alike, so that both refuse the same things:
    a period that is not a whole multiple of ``plant_dt``, a negative delay or scale, a
    scale on a node of the user's (it need not report its decision times), and process
    noise away from the paper's period (the authors' semantics are defined there only).
    A period of one substep is stored as 0, the default's, so that it names and identifies
    the condition as the default does. TimeError names the field."""
    assert registry.COMMON_DT.bounds is not None  # the common table bounds every dt
    low, high = registry.COMMON_DT.bounds
    if not low <= plant_dt <= high:
        raise TimeError("plant_dt", f"{plant_dt!r} is outside [{low}, {high}]")
    for key, value, top in (("control_period", control_period, LONGEST_TIME),
                            ("command_delay", command_delay, LONGEST_TIME),
                            ("compute_scale", compute_scale, LARGEST_COMPUTE_SCALE)):
        if not 0.0 <= value <= top:
            raise TimeError(key, f"{value!r} is outside [0.0, {top}]")
    if control_period:
        try:
            substeps_per_period(plant_dt, control_period)
        except ValueError as err:
            raise TimeError("control_period", str(err)) from None
        control_period = 0.0 if control_period == plant_dt else control_period
    if compute_scale and own_command:
        raise TimeError("compute_scale", "needs the controller's decision times, which a "
                        "node of your own (command) need not report on /controller/decisions")
    if process_noise and (plant_dt, control_period or plant_dt) != (1.0, 1.0):
        raise TimeError("plant_dt" if plant_dt != 1.0 else "control_period", "process "
                        "noise (the authors' semantics) is defined at the paper's period "
                        "only: plant_dt = control_period = 1")
    return {"dt": float(plant_dt), "control_period": float(control_period),
            "command_delay": float(command_delay), "compute_scale": float(compute_scale)}


class Diagnosis(StrEnum):
    """Who tells the controllers the fault: the fault injector's ``oracle`` (the truth, or
    what ``diagnosed_fault`` and ``detection_delay`` make of it), a ``diagnoser`` node that
    finds it in the data (ours, or a user's by ``diagnoser_command``), or ``none`` (nobody:
    the no-FDI arm, told no fault)."""

    ORACLE = "oracle"
    DIAGNOSER = "diagnoser"
    NONE = "none"

    @property
    def by_diagnoser(self) -> bool:
        """A diagnoser node speaks, not the fault injector."""
        return self is Diagnosis.DIAGNOSER

    def told_fault(self, diagnosed_fault: int | str) -> int | str:
        """The ``diagnosed_fault`` the fault injector announces under this diagnosis: with
        nobody diagnosing, no fault ('none')."""
        return "none" if self is Diagnosis.NONE else diagnosed_fault


#: Every ``diagnosis`` a condition may have.
DIAGNOSES = tuple(d.value for d in Diagnosis)


def _name_part(value: object) -> str:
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
    diagnosis: Diagnosis = Diagnosis.ORACLE
    """Who tells the controllers the fault (a ``Diagnosis``, or its value)."""
    diagnoser_command: str = ""
    """The shell-style command that starts a diagnoser node of the user's (with
    ``diagnosis: diagnoser``); empty: ours."""
    diagnosis_wait: bool = False
    """With a diagnoser: the controller (and the estimator and prognoser beside it) acts on
    the diagnoser's verdict on its own measurement, waiting for it, instead of on the
    verdict on the step before (``protocol.applicable``)."""
    control_period: float = 0.0
    """Simulated seconds between measurements, a whole multiple of ``dt`` (0: ``dt``)."""
    command_delay: float = 0.0
    """Simulated seconds from a measurement to when the command answering it applies."""
    compute_scale: float = 0.0
    """Charged compute: a command also waits this many times its decision's time."""
    rate: float = 0.0
    """Realtime at this many simulated seconds a wall second (the plant on a wall-clock
    timer: a command applies when it arrives); 0: lockstep, the plant waits for it."""
    prognoser: str = "none"
    """``PROGNOSERS``: who publishes /fuel/prognosis (no controller reads it)."""
    prognoser_command: str = ""
    """The shell-style command that starts a prognoser node of the user's (``prognoser``
    is then ``user``)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "diagnosis", Diagnosis(self.diagnosis))

    @property
    def period(self) -> float:
        """The control period (``control_period``, or ``dt`` when it is 0)."""
        return self.control_period or self.dt

    @property
    def external(self) -> bool:
        return bool(self.command)

    @property
    def mode(self) -> str:
        """The plant's mode: ``realtime`` at ``rate``, else ``lockstep``."""
        return "realtime" if self.rate else "lockstep"

    def needs_the_graph(self) -> str:
        """Why only the DDS graph can run the condition ('' when the in-process transport
        can): a node of the user's, or realtime, whose delays are the processes' own."""
        if self.external:
            return "a node of your own (command)"
        if self.diagnoser_command:
            return "a diagnoser of your own (diagnoser_command)"
        if self.rate:
            return "realtime (mode: realtime: its delays are the processes' and DDS's)"
        return ""

    @property
    def name(self) -> str:
        extra = "".join(f"_{key}{_name_part(value)}" for key, value in self.params)
        step = f"_dt{self.dt:g}" if self.dt != 1.0 else ""
        step += f"_period{self.period:g}" if self.period != self.dt else ""
        step += f"_cmddelay{self.command_delay:g}" if self.command_delay else ""
        step += f"_compute{self.compute_scale:g}" if self.compute_scale else ""
        step += f"_realtime{self.rate:g}" if self.rate else ""
        step += f"_delay{self.detection_delay}" if self.detection_delay else ""
        rule_names: dict[int | str, str] = {TRUE_DIAGNOSIS: "",
                                            NEIGHBOUR_DIAGNOSIS: "_diagnosedneighbour"}
        step += rule_names.get(self.diagnosed_fault,
                               f"_diagnosed{_name_part(self.diagnosed_fault)}")
        step += {Diagnosis.ORACLE: "", Diagnosis.NONE: "_nodiagnosis"}.get(
            self.diagnosis, "_userdiagnoser" if self.diagnoser_command else "_diagnoser")
        step += "_wait" if self.diagnosis_wait else ""
        step += f"_{self.estimator}" if self.estimator != "none" else ""
        step += {"none": "", "ours": "_prognoser"}.get(self.prognoser, "_userprognoser")
        return (f"{self.index:02d}_{self.controller}_sigma{self.noise:g}_{self.noise_mode}"
                f"_rho{self.density:g}{step}{extra}")

    def controller_params(self) -> dict:
        """What the controller node is started with (the noise: for a process-noise
        look-ahead; the density: for the controllers that have one; the plant's dt and,
        off the paper's one substep a decision, the control period). An external node takes
        its own parameters, none of ours."""
        if self.external:
            return {}
        values = {"noise_sigma": self.noise, "noise_mode": self.noise_mode, "dt": self.dt,
                  **({"control_period": self.control_period} if self.control_period else {}),
                  **dict(self.params)}
        if self.estimator != "none":
            values["measurement_topic"] = protocol.ESTIMATED_LEVELS
        if "density" in registry.defaults(self.controller):
            values["density"] = self.density
        return values

    def node_parameters(self, seed: int, faults: Sequence[str], fault_draw: str,
                        command_timeout: float = COMMAND_TIMEOUT) -> dict[str, dict]:
        """What each node of the condition's graph is started with, by node name."""
        nodes = {
            "plant": {"mode": self.mode, **({"rate": self.rate} if self.rate else {}),
                      "autostart": False, "seed": seed, "dt": self.dt,
                      "control_period": self.control_period,
                      "command_delay": self.command_delay,
                      "compute_scale": self.compute_scale,
                      "command_timeout": command_timeout, "noise_sigma": self.noise,
                      "noise_mode": self.noise_mode, "run": self.name},
            "fault_injector": {"draw": fault_draw, "faults": list(faults), "seed": seed,
                               "detection_delay": self.detection_delay,
                               "diagnosed_fault": diagnosis_parameter(self.told_fault()),
                               "announce_diagnosis": not self.diagnosis.by_diagnoser},
        }
        if self.estimator != "none":
            nodes["estimator"] = self.estimator_params()
        if self.diagnosis.by_diagnoser and not self.diagnoser_command:
            nodes["diagnoser"] = self.diagnoser_params()
        if self.prognoser == "ours":
            nodes["prognoser"] = self.prognoser_params(seed)
        if not self.external:
            nodes[self.controller] = {"seed": seed, **self.controller_params()}
        if self.diagnosis_wait:  # the nodes that act on the diagnosis, at one pace
            for node in {"estimator", "prognoser", self.controller} & nodes.keys():
                nodes[node]["diagnosis_wait"] = True
        return nodes

    def told_fault(self) -> int | str:
        """What the fault injector tells the controllers (its ``diagnosed_fault``)."""
        return self.diagnosis.told_fault(self.diagnosed_fault)

    def estimator_params(self) -> dict:
        """The filter tuned to the condition's noise, as its designer would tune it to the
        sensors' and the airframe's specification."""
        sensor = self.noise if self.noise_mode == "sensor" else 0.0
        return {"sensor_noise_sigma": sensor, "process_noise_sigma": self.noise - sensor}

    def diagnoser_params(self) -> dict:
        """Our diagnoser told the condition's sensor noise (its designer knows the
        sensors' specification), nothing of the fault."""
        return {"sensor_noise_sigma": self.noise if self.noise_mode == "sensor" else 0.0}

    def prognoser_params(self, seed: int) -> dict:
        """Our prognoser told what runs in the loop: the controller with the parameters
        its node starts with (its twin is built from them), what it is shown and the
        condition's noise."""
        controller = {"seed": seed, **self.controller_params()}
        return {"controller": self.controller,
                "controller_parameters": yaml.safe_dump(controller, default_flow_style=True,
                                                        sort_keys=True).strip(),
                "measurement_topic": controller.get("measurement_topic", protocol.LEVELS),
                "noise_sigma": self.noise, "noise_mode": self.noise_mode}

    def describe(self) -> dict:
        """The condition's fields, as trials.csv and the bags' custom_data carry them."""
        values = ({} if self.external else registry.defaults(self.controller)) \
            | self.controller_params()
        return {"condition": self.name, "controller": self.controller, "noise": self.noise,
                "noise_mode": self.noise_mode, "density": self.density,
                "dt": self.dt, "control_period": self.period,
                "command_delay": self.command_delay, "compute_scale": self.compute_scale,
                "mode": self.mode, "rate": self.rate, "epsilon": values.get("epsilon", ""),
                "horizon": values.get("horizon", ""), "command": self.command,
                "detection_delay": self.detection_delay, "diagnosed_fault": self.diagnosed_fault,
                "estimator": self.estimator, "diagnosis": self.diagnosis.value,
                "diagnoser_command": self.diagnoser_command,
                "prognoser": self.prognoser, "prognoser_command": self.prognoser_command,
                # (absent when false: the bags of earlier conditions say the same)
                **({"diagnosis_wait": True} if self.diagnosis_wait else {}),
                **{key: value for key, value in self.params}}


def diagnosis_parameter(rule: int | str) -> str:
    """The fault injector's ``diagnosed_fault`` value for a condition's."""
    names: dict[int | str, str] = {TRUE_DIAGNOSIS: "truth", NEIGHBOUR_DIAGNOSIS: "neighbour"}
    return names.get(rule, str(rule))


#: A campaign's faults when it names none: the paper's seven.


PAPER_FAULTS = tuple(fault_strings.canonical(n) for n in range(7))

TRANSPORTS = ("dds", "in-process")
