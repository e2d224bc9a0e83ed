"""The controllers by name, each with its parameter table and how to build it from the
parameters' values: one place that the node, the campaign and the tests all read."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from c130_fuel_sim.parameters import Param
from c130_fuel_sim.plant import NOISE_MODES, NoiseSpec

from .controller import AllOpen, Controller, NoControl, RandomValves
from .mpc import MAX_HORIZON, MpcConfig, MpcController
from .rl import ExplorationConfig, OfflineRL, OnlineRL, StartupConfig
from .tree_backup import EPISODE_ORDERS, TreeBackupConfig

COMMON = (
    Param("seed", 0, "controller seed; each trial reseeds with (seed, the plant's trial seed)",
          bounds=(0, 2**31 - 1)),
    Param("dt", 1.0, "the model's step in seconds (as the plant's dt)", bounds=(1e-3, 60.0)),
    Param("noise_sigma", 0.0, "process noise the look-ahead applies (noise_mode process only; "
          "the authors' implementation)", bounds=(0.0, 1.0)),
    Param("noise_mode", "sensor", "sensor: noise-free look-ahead; process: noisy look-ahead",
          choices=NOISE_MODES),
)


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


@dataclass(frozen=True)
class ControllerSpec:
    params: tuple[Param, ...]
    build: Callable[[dict], Controller]


def _common(values) -> dict:
    return {"dt": values["dt"], "seed": values["seed"],
            "noise": NoiseSpec(values["noise_sigma"], values["noise_mode"])}


def _tree_backup(values) -> dict:
    return {"learning": TreeBackupConfig(values["alpha"], values["gamma"], values["depth"],
                                         values["lookahead"], values["episode_order"]),
            "startup": StartupConfig(values["coverage"])}


CONTROLLERS: dict[str, ControllerSpec] = {
    "none": ControllerSpec((), lambda v: NoControl(**_common(v))),
    "all_open": ControllerSpec((), lambda v: AllOpen(**_common(v))),
    "random": ControllerSpec((), lambda v: RandomValves(**_common(v))),
    "mpc": ControllerSpec(
        (Param("horizon", 1, "N: look-ahead steps of the breadth-first search (N = 4 takes "
               "seconds and gigabytes a decision)", bounds=(1, MAX_HORIZON)),
         Param("density", 1.0, "rho: fraction of the 64 actions advanced per expansion",
               bounds=(0.01, 1.0))),
        lambda v: MpcController(MpcConfig(v["horizon"], v["density"]), **_common(v))),
    "offline_rl": ControllerSpec(
        _learning(depth=30, lookahead=10),
        lambda v: OfflineRL(**_tree_backup(v), **_common(v))),
    "online_rl": ControllerSpec(
        _learning(depth=5, lookahead=5) + (
            Param("epsilon", 0.4, "probability that a step explores", bounds=(0.0, 1.0)),
            Param("density", 0.5, "rho: probability that a neighbouring state starts an "
                  "episode", bounds=(0.0, 1.0)),
            Param("on_new_fault", "restart", "restart: a new diagnosis resets the weights; "
                  "continue: learning goes on from them", choices=("restart", "continue"))),
        lambda v: OnlineRL(exploration=ExplorationConfig(v["epsilon"], v["density"],
                                                         v["on_new_fault"]),
                           **_tree_backup(v), **_common(v))),
}


def parameters(kind: str) -> tuple[Param, ...]:
    return COMMON + CONTROLLERS[kind].params


def param(kind: str, name: str) -> Param:
    return next(p for p in parameters(kind) if p.name == name)


def defaults(kind: str) -> dict:
    return {p.name: p.default for p in parameters(kind)}


def build(kind: str, **overrides) -> Controller:
    """A controller from its parameter values (defaults: the paper's Table 1)."""
    unknown = set(overrides) - set(defaults(kind))
    if unknown:
        raise ValueError(f"{kind} has no parameter {sorted(unknown)[0]!r}")
    return CONTROLLERS[kind].build({**defaults(kind), **overrides})
