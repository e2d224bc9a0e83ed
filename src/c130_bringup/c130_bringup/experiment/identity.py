"""What a condition's results depend on (its identity), without ROS: a kept result is one
whose identity is unchanged, and a change is said in words (``identity_changes``).
"""
from __future__ import annotations

import hashlib
import json
import re
import shlex
from collections.abc import Sequence
from pathlib import Path

from c130_bringup.experiment.conditions import COMMAND_TIMEOUT, Condition
from c130_bringup.experiment.version import project_version
from c130_fuel_sim import parameters
from c130_ftc_controllers import registry
from c130_ftc_controllers.diagnoser import DIAGNOSER
from c130_ftc_controllers.estimator import ESTIMATOR
from c130_ftc_controllers.prognoser import PROGNOSER


def condition_identity(condition: Condition, seed: int, faults: Sequence[str], fault_draw: str,
                       command_timeout: float = COMMAND_TIMEOUT, transport: str = "dds") -> dict:
    """Everything a condition's results depend on: every resolved parameter of every node
    (defaults included, so a changed default changes it), the campaign's seed, trials,
    faults and fault draw, the transport that ran it and the project's version. A kept
    result is one whose identity is unchanged."""
    nodes = condition.node_parameters(seed, faults, fault_draw, command_timeout)
    tables = {"plant": parameters.PLANT, "fault_injector": parameters.FAULT_INJECTOR,
              "estimator": ESTIMATOR, "diagnoser": DIAGNOSER, "prognoser": PROGNOSER}
    if not condition.external:
        tables[condition.controller] = registry.parameters(condition.controller)
    resolved = {node: parameters.resolve(tables[node], values) for node, values in nodes.items()}
    if not condition.diagnosis_wait:  # (absent: earlier identities unchanged)
        for values in resolved.values():
            values.pop("diagnosis_wait", None)
    identity = {"condition": condition.name, "controller": condition.controller,
                "trials": condition.trials, "seed": seed, "faults": list(faults),
                "fault_draw": fault_draw, "transport": transport, "nodes": resolved,
                "version": project_version()}
    if condition.external:
        identity["command"] = condition.command
    if condition.diagnoser_command:
        identity["diagnoser_command"] = condition.diagnoser_command
    if condition.prognoser != "none":  # (absent otherwise: earlier identities unchanged)
        identity["prognoser"] = condition.prognoser
    if condition.prognoser_command:
        identity["prognoser_command"] = condition.prognoser_command
    # Every argument after the program (python3 my_node.py) and every string parameter
    # (a policy file) that names a file: a changed file is a changed condition.
    words = [word for command in (condition.command, condition.diagnoser_command,
                                  condition.prognoser_command)
             for word in shlex.split(command)[1:]] + [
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

    def flat(value: object, prefix: str = "") -> dict[str, object]:
        if isinstance(value, dict):
            return {k: v for key, item in value.items()
                    for k, v in flat(item, f"{prefix}{key}.").items()}
        return {prefix[:-1]: value}

    def shown(value: object) -> str:  # a digest or revision by its first 12 digits, as git does
        text = str(value)
        return text[:12] if re.fullmatch(r"[0-9a-f]{20,}(-dirty)?", text) else text

    before, after = flat(old), flat(new)
    keys = sorted(set(before) | set(after), key=lambda k: (k.count("."), k))  # top level first
    return [f"{key} {shown(before.get(key, '(none)'))} -> {shown(after.get(key, '(none)'))}"
            for key in keys if before.get(key) != after.get(key)]


def bag_custom_data(condition: Condition, identity: dict) -> dict[str, str]:
    """What a condition's bag says it holds (its metadata's custom_data): the condition's
    fields and its identity, which ``evaluate`` holds against campaign.json's."""
    return {k: str(v) for k, v in {**condition.describe(),
                                   "identity_digest": identity_digest(identity),
                                   "identity": json.dumps(identity, sort_keys=True)}.items()}
