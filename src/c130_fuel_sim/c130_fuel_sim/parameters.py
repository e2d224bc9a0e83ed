"""Parameter tables, with no ROS in them: one row per parameter (name, default, meaning,
what it may be). The nodes declare them through ``node_parameters``; campaigns and the
in-process harness read the same tables to resolve every value a node will run with.
"""
from __future__ import annotations

import array
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from . import faults, fuel_system
from .scenarios import DRAWS, diagnosis_rule


class ParameterError(ValueError):
    """A parameter value the node refuses to run with."""


@dataclass(frozen=True)
class Param:
    """One row of a node's parameter table.

    ``bounds`` is an inclusive (low, high) for numbers and for each element of a number
    array; ``choices`` the allowed strings; ``parse`` reads a string (each element of a
    string array) and raises ValueError with a sentence for one it refuses, ``form``
    saying what it takes.
    """

    name: str
    default: Any
    description: str
    bounds: tuple[float, float] | None = None
    choices: tuple[str, ...] | None = None
    parse: Callable[[str], Any] | None = None
    form: str = ""

    def allowed(self) -> str:
        if self.form:
            return self.form
        each = isinstance(self.default, (list, tuple))
        if self.choices:
            return ("each " if each else "") + "one of " + ", ".join(repr(c)
                                                                  for c in self.choices)
        if self.bounds:
            kind = ("integers" if each else "an integer") if self.integral else \
                ("numbers" if each else "a number")
            return f"{kind}{' each' if each else ''} in [{self.bounds[0]}, {self.bounds[1]}]"
        return {bool: "true or false", str: "a string"}.get(
            type(self.default), f"a {type(self.default).__name__}")

    def coerce(self, value: Any) -> Any:
        """``value`` as the type of the default: YAML, the command line and Python write
        0 for 0.0, and 2 for the fault '2' (a string a number means something in: one with
        ``parse``), and a node refuses a change of type."""
        sample = self.default[0] if isinstance(self.default, (list, tuple)) and self.default \
            else self.default
        convert = {float: float, str: str if self.parse else None}.get(type(sample))
        if isinstance(self.default, (list, tuple)):
            return [convert(v) if convert and not isinstance(v, bool) else v for v in value]
        if convert and isinstance(value, int) and not isinstance(value, bool):
            return convert(value)
        return value

    @property
    def integral(self) -> bool:
        sample = self.default[0] if isinstance(self.default, (list, tuple)) and self.default \
            else self.default
        return isinstance(sample, int) and not isinstance(sample, bool)

    def check(self, value: Any) -> None:
        """ParameterError unless ``value`` is allowed (its type is checked by the caller:
        rclpy for a node, the config loader for a campaign)."""
        # rclpy hands a set integer or double array over as an array.array
        values = list(value) if isinstance(value, (list, tuple, array.array)) else [value]
        if isinstance(self.default, (list, tuple)) and not values:
            raise ParameterError(f"parameter '{self.name}' must not be empty; {self.allowed()}")
        for item in values:
            ok = True
            if self.parse is not None:
                try:
                    self.parse(item)
                except ValueError as err:
                    raise ParameterError(f"parameter '{self.name}' is {value!r}: {err}") \
                        from None
            elif self.choices is not None:
                ok = item in self.choices
            elif self.bounds is not None:
                ok = self.bounds[0] <= item <= self.bounds[1]
            if not ok:
                raise ParameterError(
                    f"parameter '{self.name}' is {value!r}; it must be {self.allowed()}")


def resolve(table: tuple[Param, ...], values: dict) -> dict:
    """Every parameter of ``table`` with its value: ``values`` over the defaults.
    ParameterError for a name the table does not have or a value it refuses."""
    by_name = {p.name: p for p in table}
    unknown = sorted(set(values) - set(by_name))
    if unknown:
        raise ParameterError(f"unknown parameter '{unknown[0]}'; the node takes "
                             + ", ".join(sorted(by_name)))
    resolved = {p.name: values.get(p.name, p.default) for p in table}
    for param in table:
        param.check(resolved[param.name])
    return resolved


PLANT = (
    Param("mode", "lockstep", "lockstep: step on each answered command; realtime: step on a "
          "wall-clock timer", choices=("lockstep", "realtime")),
    Param("dt", 1.0, "simulated seconds per substep (the model's dt, plant_dt; model.md: "
          "dt = 1)", bounds=(1e-3, 60.0)),
    Param("control_period", 0.0, "simulated seconds between measurements, a whole multiple "
          "of dt (the valves held between commands; 0: dt, the paper's one substep a "
          "decision)", bounds=(0.0, 3600.0)),
    Param("command_delay", 0.0, "simulated seconds from a measurement to when the command "
          "answering it applies (from the first substep starting then or after)",
          bounds=(0.0, 3600.0)),
    Param("compute_scale", 0.0, "charged compute: a command also waits this many times "
          "its controller's decision time (what /controller/decisions reports) in "
          "simulated seconds; 0: decisions cost no sim time", bounds=(0.0, 1e6)),
    Param("command_timeout", 2.0, "lockstep: wall seconds to wait for a command before the "
          "valves are held and a missed deadline is counted", bounds=(1e-3, 3600.0)),
    Param("rate", 10.0, "realtime: simulated seconds per wall-clock second (substeps every "
          "dt / rate wall seconds)", bounds=(0.01, 1000.0)),
    Param("noise_sigma", 0.0, "standard deviation sigma of the multiplicative noise gain "
          "g ~ N(1, sigma)", bounds=(0.0, 1.0)),
    Param("noise_mode", "sensor", "sensor: noisy measurements (the paper's text); process: "
          "noisy state (the authors' code)", choices=fuel_system.NOISE_MODES),
    Param("seed", 0, "noise seed of the next trial; later trials take the next ones in "
          "sequence (seed+1, seed+2, ...)", bounds=(0, 2**31 - 1)),
    Param("autostart", True, "start the first trial once a leak scenario has arrived; "
          "otherwise wait for ~/reset"),
    Param("run", "", "name of the run the trials belong to: a new name numbers the next "
          "trial 0 again (sim time goes on), so one graph can serve condition after "
          "condition of a campaign"),
    Param("next_trial", 0, "number of the next trial; later trials count on from it (a new "
          "run starts again at 0): a graph runs a trial again under its own number",
          bounds=(0, 2**31 - 1)),
    Param("command_author", "", "the node whose valve commands count ('/mpc' or 'mpc'): "
          "every other writer's are refused and counted (rejected_foreign); '': any "
          "writer's, and a trial in which more than one writer was matched is contested"),
    Param("clock_after_ns", -1, "the stamp (ns) the next trial starts after, at start-up "
          "(the last stamp of the plant this one replaces) or when set (a condition that "
          "adds trials to its bag); sim time never goes back (-1: from 0)",
          bounds=(-1, 2**62)),
)

#: Whether a node that acts on a diagnoser's verdicts (a controller, the estimator, the
#: prognoser) waits for the verdict on its own measurement (``protocol.applicable``).
DIAGNOSIS_WAIT = Param("diagnosis_wait", False, "act on the diagnoser's verdict on this "
                       "step's measurement, waiting for it (false: on its verdict on the "
                       "step before, the protocol's one step of delay)")

SCENARIO_FORM = ("none, a paper fault number 0-6, or faults 'KIND COMPONENT [NAME=VALUE]' "
                 "joined by ' + ' (e.g. 'pump_failure T1 + leak T4 onset=5')")

FAULT_INJECTOR = (
    Param("draw", "fixed", "fixed: always 'fault'; random: drawn from 'faults' with 'seed'; "
          "sequential: 'faults' in order, cycling (a draw at start-up and on every "
          "~/next_scenario)", choices=DRAWS),
    Param("fault", "none", "the scenario when draw is fixed", parse=faults.parse,
          form=SCENARIO_FORM),
    Param("faults", [faults.canonical(n) for n in range(fuel_system.N_TANKS + 1)],
          "the scenarios random and sequential draws take", parse=faults.parse,
          form="each " + SCENARIO_FORM),
    Param("seed", 0, "seed of the random fault draws", bounds=(0, 2**31 - 1)),
    Param("leak_constant", fuel_system.DEFAULT_LEAK_CONSTANT, "leak constant F of every leak "
          "that sets none (F=...): the leaking tank loses 1/F of its fuel per second",
          bounds=(0.1, 1e6)),
    Param("onset_step", 0, "trial step from which every fault that sets none (onset=...) "
          "is present", bounds=(0, faults.MAX_ONSET)),
    Param("announce_diagnosis", True, "tell the controllers the diagnosis on /fuel/diagnosis; "
          "false: a diagnoser node finds it (the injector injects and stays silent)"),
    Param("detection_delay", 0, "steps between each fault's onset and the diagnosis of it "
          "reaching the controllers", bounds=(0, 1_000_000)),
    Param("first_draw", 0, "the draw the draws start at whenever they start afresh (at "
          "start-up, or when a draw parameter is set): trial N's scenario is draw N, so a "
          "graph gets a trial's scenario again", bounds=(0, 2**31 - 1)),
    Param("first_scenario_id", 0, "the id the next announcement takes at least, at "
          "start-up or when set (ids only grow: an injector that replaces another, or a "
          "condition that adds trials to its bag, continues the ids)",
          bounds=(0, 2**31 - 1)),
    Param("diagnosed_fault", "truth", "what the diagnosis names: truth (or -1); neighbour "
          "(or -2: every fault on the neighbouring tank or valve, T1-T2, TLA-TRA, T3-T4); "
          "nominal (the true faults with default magnitudes); or this scenario whatever "
          "is true (a wrong diagnosis)", parse=diagnosis_rule,
          form="truth, neighbour, nominal, -1, -2, or " + SCENARIO_FORM),
)
