"""What a condition's graph is made of: its roles (the nodes it starts, in the order it
starts them), each role's executable, node name and output, the matches a trial waits
for on the command path, and the params files the nodes start with.
"""
from __future__ import annotations

from pathlib import Path

import yaml

from c130_bringup.experiment.conditions import Condition
from c130_fuel_sim import protocol

#: How often one role may die in one condition: the last death fails the condition (a node
#: that dies again and again is broken, and restarting it would loop).
MAX_DEATHS = 3
#: Steps a replacement plant leaves after the last stamp the graph saw (a step may have
#: gone out to the controller before the plant's /clock of it did).
CLOCK_MARGIN_STEPS = 10
#: Roles in the order a graph starts them: the recorder first, so it misses nothing.
ROLES = ("recorder", "plant", "fault_injector", "estimator", "diagnoser", "prognoser",
         "controller")
#: Each role's package and executable (a controller's depends on the condition).
EXECUTABLES = {"recorder": ("c130_bringup", "recorder"), "plant": ("c130_fuel_sim", "plant"),
               "fault_injector": ("c130_fuel_sim", "fault_injector"),
               "estimator": ("c130_ftc_controllers", "estimator"),
               "diagnoser": ("c130_ftc_controllers", "diagnoser"),
               "prognoser": ("c130_ftc_controllers", "prognoser"),
               "live": ("c130_bringup", "live")}
#: Each role's own writer, by which a process of it is known to be up.
OUTPUTS = {"recorder": protocol.DIAGNOSTICS, "plant": protocol.LEVELS,
           "fault_injector": protocol.LEAK, "estimator": protocol.ESTIMATED_LEVELS,
           "diagnoser": protocol.DIAGNOSIS, "prognoser": protocol.PROGNOSIS,
           "controller": protocol.VALVE_CMD}
#: The matches on the command path (a reader's, as the plant and the recorder count them,
#: and our controller's writers') that a new process of each role must make before a
#: trial: the readers are volatile, so a command sent before its writer and reader have
#: both matched is lost.
LINKS = {"plant": ("plant.command", "controller.command"),
         "recorder": ("recorder.command", "recorder.decisions", "controller.command",
                      "controller.decisions"),
         "controller": ("plant.command", "recorder.command", "recorder.decisions",
                        "controller.command", "controller.decisions")}


class GraphFailed(RuntimeError):
    """A node the graph cannot go on without has died, or did not come up."""


def node_names(condition: Condition) -> dict[str, str]:
    """Each role's node name (which keys its parameters)."""
    return {"plant": "plant", "fault_injector": "fault_injector", "estimator": "estimator",
            "diagnoser": "diagnoser", "prognoser": "prognoser",
            "controller": "" if condition.external else condition.controller,
            "recorder": "recorder", "live": "live"}


def write_params(path: Path, node_name: str, values: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({node_name: {"ros__parameters": values}}, sort_keys=True))
    return path
