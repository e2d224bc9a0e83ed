"""A rule of thumb as a controller plugin: open both valves of every mirror pair of tanks
(T1/T4, T2/T3, TLA/TRA) whose levels differ by more than ``threshold``. The shared conduit
then pulls the pair towards each other's level. The whole plugin is this file and one
entry point."""
from __future__ import annotations

import numpy as np

from c130_fuel_sim import model
from c130_fuel_sim.parameters import Param
from c130_ftc_controllers.controller import Controller
from c130_ftc_controllers.registry import ControllerSpec, common_arguments

MIRROR = np.arange(model.N_TANKS)[::-1]   # tank i's mirror image is tank 5 - i


class MirrorPairs(Controller):
    name = "mirror_pairs"

    def __init__(self, threshold: float = 1.0, **common):
        self.threshold = threshold
        super().__init__(**common)

    def choose(self, measured):
        uneven = np.abs(measured - measured[MIRROR]) > self.threshold
        return int(model.action_index(uneven))


SPEC = ControllerSpec(
    params=(Param("threshold", 1.0, "open a mirror pair once its levels differ by more "
                  "than this", bounds=(0.0, 100.0)),),
    build=lambda v: MirrorPairs(v["threshold"], **common_arguments(v)))
