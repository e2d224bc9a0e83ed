"""Parameter tables, with no ROS in them: one row per parameter (name, default, meaning,
what it may be). The nodes declare them through ``node_support``; campaigns and the
in-process harness read the same tables to resolve every value a node will run with.
"""
from __future__ import annotations

import array
from dataclasses import dataclass
from typing import Any

from . import fuel_system
from .scenarios import DRAWS


class ParameterError(ValueError):
    """A parameter value the node refuses to run with."""


@dataclass(frozen=True)
class Param:
    """One row of a node's parameter table.

    ``bounds`` is an inclusive (low, high) for numbers and for each element of a number
    array; ``choices`` the allowed strings.
    """

    name: str
    default: Any
    description: str
    bounds: tuple[float, float] | None = None
    choices: tuple[str, ...] | None = None

    def allowed(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.bounds:
            kind = "integers" if self.integral else "numbers"
            each = " each" if isinstance(self.default, (list, tuple)) else ""
            return f"{kind}{each} in [{self.bounds[0]}, {self.bounds[1]}]"
        return f"a {type(self.default).__name__}"

    @property
    def integral(self) -> bool:
        sample = self.default[0] if isinstance(self.default, (list, tuple)) and self.default \
            else self.default
        return isinstance(sample, int) and not isinstance(sample, bool)

    def check(self, value) -> None:
        """ParameterError unless ``value`` is allowed (its type is checked by the caller:
        rclpy for a node, the config loader for a campaign)."""
        # rclpy hands a set integer or double array over as an array.array
        values = list(value) if isinstance(value, (list, tuple, array.array)) else [value]
        if isinstance(self.default, (list, tuple)) and not values:
            raise ParameterError(f"parameter '{self.name}' must not be empty; {self.allowed()}")
        for item in values:
            ok = True
            if self.choices is not None:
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
    Param("dt", 1.0, "simulated seconds per step (the model's dt)", bounds=(1e-3, 60.0)),
    Param("command_timeout", 2.0, "lockstep: wall seconds to wait for a command before the "
          "valves are held and a missed deadline is counted", bounds=(1e-3, 3600.0)),
    Param("rate", 10.0, "realtime: steps per wall-clock second", bounds=(0.01, 1000.0)),
    Param("noise_sigma", 0.0, "standard deviation of the multiplicative noise gain",
          bounds=(0.0, 1.0)),
    Param("noise_mode", "sensor", "sensor: noisy measurements; process: noisy state",
          choices=fuel_system.NOISE_MODES),
    Param("seed", 0, "noise seed of the next trial; later trials take the next ones in "
          "sequence", bounds=(0, 2**31 - 1)),
    Param("autostart", True, "start the first trial once a leak scenario has arrived; "
          "otherwise wait for ~/reset"),
    Param("run", "", "name of the run the trials belong to: a new name numbers the next "
          "trial 0 again (sim time goes on), so one graph can serve condition after "
          "condition of a campaign"),
)

FAULT_INJECTOR = (
    Param("draw", "fixed", "fixed: always 'fault'; random: drawn from 'faults' with 'seed'; "
          "sequential: 'faults' in order, cycling (a draw at start-up and on every "
          "~/next_scenario)", choices=DRAWS),
    Param("fault", 0, "the leaking tank when draw is fixed: 0 none, 1-6 = T1 T2 TLA TRA T3 T4",
          bounds=(0, fuel_system.N_TANKS)),
    Param("faults", list(range(fuel_system.N_TANKS + 1)), "the faults random and sequential draws "
          "take", bounds=(0, fuel_system.N_TANKS)),
    Param("seed", 0, "seed of the random fault draws", bounds=(0, 2**31 - 1)),
    Param("leak_constant", fuel_system.DEFAULT_LEAK_CONSTANT, "leak constant F: the leaking tank "
          "loses 1/F of its fuel per second", bounds=(0.1, 1e6)),
    Param("onset_step", 0, "trial step from which the tank leaks", bounds=(0, 1_000_000)),
    Param("detection_delay", 0, "steps between the onset and the diagnosis reaching the "
          "controllers", bounds=(0, 1_000_000)),
    Param("diagnosed_fault", -1, "the fault the diagnosis names: -1 the true one; -2 the "
          "true one's neighbour (T1-T2, TLA-TRA, T3-T4 confused); 0-6 this one whatever "
          "leaks (a wrong diagnosis)", bounds=(-2, fuel_system.N_TANKS)),
)
