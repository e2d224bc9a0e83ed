"""A policy trained in Gymnasium (``train.py``) as a controller plugin: a linear score per
valve configuration over the environment's observation (measured levels, diagnosed
fault, a bias), acted on greedily. What the controller node is told is exactly what the
environment observed during training (``gym_env.observation``), so the policy runs in
the ROS graph as it ran in training."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from c130_fuel_sim import model, ties
from c130_fuel_sim.gym_env import observation
from c130_fuel_sim.parameters import Param, ParameterError
from c130_ftc_controllers.controller import Controller
from c130_ftc_controllers.registry import ControllerSpec, common_arguments

N_INPUTS = model.N_TANKS + model.N_TANKS + 1 + 1   # levels, fault one-hot, bias


def scores(weights: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """One score per action: ``weights`` (64, 14) times [levels / 100, fault one-hot, 1]."""
    inputs = np.concatenate([obs[:model.N_TANKS] / model.FULL_LEVEL, obs[model.N_TANKS:], [1.0]])
    return weights @ inputs


def act(weights: np.ndarray, obs: np.ndarray) -> int:
    """The best-scoring action, ties to the lowest action number (model.md's rule)."""
    return ties.lowest(-scores(weights, obs))


def load(path) -> np.ndarray:
    path = Path(path)
    if not path.is_file():
        raise ParameterError(f"parameter 'policy_file' is {str(path)!r}; no such file "
                             "(train one: ros2 run c130_example_controllers train --out FILE)")
    weights = np.load(path)["weights"]
    if weights.shape != (len(model.ACTIONS), N_INPUTS):
        raise ParameterError(f"parameter 'policy_file' is {str(path)!r}; its weights are "
                             f"{weights.shape}, not {(len(model.ACTIONS), N_INPUTS)}")
    return weights


class LearnedPolicy(Controller):
    name = "learned_policy"

    def __init__(self, weights: np.ndarray, **common):
        self.weights = weights
        super().__init__(**common)

    def refusal(self, scenario):
        if scenario.paper_dynamics:
            return ""
        return (f"learned_policy observes the paper's faults (C130Fuel-v0) and cannot be "
                f"told {str(scenario)!r}")

    def choose(self, measured):
        return act(self.weights, observation(measured, self.predict.scenario))


SPEC = ControllerSpec(
    params=(Param("policy_file", "", "the .npz a training run saved (train --out FILE)"),),
    build=lambda v: LearnedPolicy(load(v["policy_file"]), **common_arguments(v)))
