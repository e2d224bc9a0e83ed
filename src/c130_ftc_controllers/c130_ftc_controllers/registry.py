"""The controllers by name, each with its parameter table and how to build it from the
parameters' values: one place that the node, the campaign and the tests all read.

Besides the built-in ones, any installed package can add controllers under the entry
point group ``c130_ftc_controllers.controllers``: each entry point names a
``ControllerSpec`` (docs/bring-your-own-controller.md). A plugin is then usable by its
entry point's name everywhere a built-in is.
"""
from __future__ import annotations

import functools
import importlib.metadata
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from c130_fuel_sim import protocol
from c130_fuel_sim.parameters import DIAGNOSIS_WAIT, Param, ParameterError, resolve
from c130_fuel_sim.plant import NOISE_MODES, NoiseSpec

from .controller import AllOpen, Controller, NoControl, RandomValves
from .mpc import MAX_HORIZON, MPC_COSTS, MpcConfig, MpcController
from .neural_rl import NeuralRL, load_controller_network
from .rl import ExplorationConfig, OfflineRL, OnlineRL, StartupConfig
from .tree_backup import EPISODE_ORDERS, TreeBackupConfig

#: About a horizon-4 search's evaluations (seconds and a gigabyte a decision here).
MAX_EVALUATION_BUDGET = 10_000_000

COMMON = (
    Param("seed", 0, "controller seed; each trial reseeds with (seed, the plant's trial seed)",
          bounds=(0, 2**31 - 1)),
    Param("dt", 1.0, "the model's substep in seconds (as the plant's dt)",
          bounds=(1e-3, 60.0)),
    Param("control_period", 0.0, "seconds between decisions, a whole multiple of dt, as the "
          "plant's (0: dt, the paper's one substep a decision)", bounds=(0.0, 3600.0)),
    Param("evaluation_budget", 0, "the most model evaluations (one state advanced one "
          "control period) one decision may spend, its learning included (0: none)",
          bounds=(0, MAX_EVALUATION_BUDGET)),
    Param("noise_sigma", 0.0, "process noise the look-ahead applies (noise_mode process only; "
          "the authors' implementation)", bounds=(0.0, 1.0)),
    Param("noise_mode", "sensor", "sensor: noise-free look-ahead; process: noisy look-ahead",
          choices=NOISE_MODES),
    Param("measurement_topic", protocol.LEVELS, "the levels the controller acts on: the "
          f"sensors' {protocol.LEVELS}, or the estimator node's {protocol.ESTIMATED_LEVELS}",
          choices=(protocol.LEVELS, protocol.ESTIMATED_LEVELS)),
    DIAGNOSIS_WAIT,
)


COMMON_DT = next(p for p in COMMON if p.name == "dt")


def _learning(depth: int, lookahead: int) -> tuple[Param, ...]:
    return (
        Param("alpha", 0.1, "learning rate", bounds=(0.0, 1.0)),
        Param("gamma", 0.75, "discount", bounds=(0.0, 1.0)),
        Param("depth", depth, "d: most actions per episode", bounds=(1, 1000)),
        Param("lookahead", lookahead, "n: steps each return looks ahead (<= depth)",
              bounds=(1, 1000)),
        Param("coverage", 1e-4, "fraction of the 10^6 grid states start-up learning starts "
              "episodes from (1e-4: 100 episodes)", bounds=(1e-6, 1.0)),
        Param("episode_order", "sequential", "sequential: each episode learns from the "
              "weights the one before left (Algorithm 3); batched: episodes side by side",
              choices=EPISODE_ORDERS),
    )


ENTRY_POINT_GROUP = "c130_ftc_controllers.controllers"


@dataclass(frozen=True)
class ControllerSpec:
    """What makes a controller usable by name: its own parameters (the common ones, seed,
    dt, control_period, evaluation_budget, noise_sigma, noise_mode, measurement_topic and
    diagnosis_wait, are added for every controller),
    how to build it from the values of all of them, and what it does in a phrase (its
    node's ``--help`` and docs/nodes.md say it)."""

    params: tuple[Param, ...]
    build: Callable[[dict], Controller]
    summary: str = ""


class UnknownController(ValueError):
    """A name no built-in controller and no installed plugin has."""


def common_arguments(values: dict[str, Any]) -> dict[str, Any]:
    """The ``Controller`` keywords every controller is built with (dt, control_period,
    evaluation_budget, seed, noise), from the values of the common parameters: a plugin's
    ``build`` passes them on."""
    return {"dt": values["dt"], "control_period": values["control_period"],
            "evaluation_budget": values["evaluation_budget"] or None, "seed": values["seed"],
            "noise": NoiseSpec(values["noise_sigma"], values["noise_mode"])}


def _tree_backup(values: dict[str, Any]) -> dict[str, Any]:
    return {"learning": TreeBackupConfig(values["alpha"], values["gamma"], values["depth"],
                                         values["lookahead"], values["episode_order"]),
            "startup": StartupConfig(values["coverage"])}


BUILT_IN: dict[str, ControllerSpec] = {
    "none": ControllerSpec((), lambda v: NoControl(**common_arguments(v)),
                           "every valve closed at every step (the open-loop baseline)"),
    "all_open": ControllerSpec((), lambda v: AllOpen(**common_arguments(v)),
                               "every valve open at every step"),
    "random": ControllerSpec((), lambda v: RandomValves(**common_arguments(v)),
                             "a uniformly drawn valve configuration at every step"),
    "mpc": ControllerSpec(
        (Param("horizon", 1, "N: control periods the breadth-first search looks ahead "
               "(N = 4 takes 2 s and 0.9 GB a decision here); with an evaluation_budget, "
               "the least it looks, deeper while whole levels fit", bounds=(1, MAX_HORIZON)),
         Param("density", 1.0, "rho: fraction of the 64 actions advanced per expansion",
               bounds=(0.01, 1.0)),
         Param("mpc_cost", "lowest", "lowest: a first action costs the lowest imbalance "
               "anywhere on its paths (the paper's); path: each path costs the worst "
               "imbalance along it, a first action its best path", choices=MPC_COSTS)),
        lambda v: MpcController(MpcConfig(v["horizon"], v["density"], v["mpc_cost"]),
                                **common_arguments(v)),
        "model predictive control: a breadth-first search over valve actions on the "
        "diagnosed model, keeping the least imbalanced state it finds"),
    "offline_rl": ControllerSpec(
        _learning(depth=30, lookahead=10),
        lambda v: OfflineRL(**_tree_backup(v), **common_arguments(v)),
        "offline RL: a linear value function learnt by variable n-step tree backup from "
        "start-up episodes on the diagnosed model, then acted on greedily"),
    "online_rl": ControllerSpec(
        _learning(depth=5, lookahead=5) + (
            Param("epsilon", 0.4, "probability that a step explores", bounds=(0.0, 1.0)),
            Param("density", 0.5, "rho: probability that a neighbouring state starts an "
                  "episode", bounds=(0.0, 1.0)),
            Param("on_new_fault", "restart", "restart: a new diagnosis resets the weights; "
                  "continue: learning goes on from them", choices=("restart", "continue"))),
        lambda v: OnlineRL(exploration=ExplorationConfig(v["epsilon"], v["density"],
                                                         v["on_new_fault"]),
                           **_tree_backup(v), **common_arguments(v)),
        "online RL: the tree-backup learner of offline_rl, which also explores and learns "
        "at every step of the trial"),
    "neural_rl": ControllerSpec(
        (Param("weights", "", "the trained Q-network (.npz written by train_neural_rl); "
               "'' for the packaged one (train_neural_rl --seed 0)"),),
        lambda v: NeuralRL(load_controller_network(v["weights"]), **common_arguments(v)),
        "a Q-network over the state, trained ahead by fitted Q iteration (beyond the "
        "paper), acted on greedily"),
}


@functools.cache
def controllers() -> dict[str, ControllerSpec]:
    """Every controller by name: the built-in ones, then the installed plugins."""
    found = dict(BUILT_IN)
    for entry in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if entry.name in found:
            raise ValueError(f"plugin {entry.value} ({entry.dist.name if entry.dist else '?'})"
                             f" takes the name {entry.name!r}, which is already a controller")
        spec = entry.load()
        if not isinstance(spec, ControllerSpec):
            raise TypeError(f"entry point {entry.name} = {entry.value} is not a ControllerSpec")
        clash = {p.name for p in spec.params} & {p.name for p in COMMON}
        if clash:
            raise ValueError(f"plugin {entry.name} declares {sorted(clash)[0]!r}, which every "
                             "controller already has")
        found[entry.name] = spec
    return found


def spec(kind: str) -> ControllerSpec:
    known = controllers()
    if kind not in known:
        raise UnknownController(f"unknown controller {kind!r} (choose from "
                                f"{', '.join(sorted(known))})")
    return known[kind]


def parameters(kind: str) -> tuple[Param, ...]:
    return COMMON + spec(kind).params


def param(kind: str, name: str) -> Param:
    return next(p for p in parameters(kind) if p.name == name)


def defaults(kind: str) -> dict:
    return {p.name: p.default for p in parameters(kind)}


def build(kind: str, **overrides: Any) -> Controller:
    """A controller from its parameter values (defaults: the paper's Table 1), each
    checked against its table as the node and the campaign check it: ParameterError (a
    ValueError) names the first unknown or refused one."""
    try:
        values = resolve(parameters(kind), overrides)
    except ParameterError as err:
        raise ParameterError(f"{kind}: {err}") from None
    return spec(kind).build(values)
