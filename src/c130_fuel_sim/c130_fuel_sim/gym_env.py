"""The fuel system as a Gymnasium environment, for training learning controllers on the
same model core the plant node steps: ``gymnasium.make("C130Fuel-v0")`` once this module
is imported (or ``gymnasium.make("c130_fuel_sim.gym_env:C130Fuel-v0")``, which imports it).

- Action: ``Discrete(64)``, the project's numbering (``model.ACTIONS``: V1 the high bit).
- Observation: what a controller node is told. ``C130Fuel-v0``, 13 floats: the six
  measured levels (noisy as the plant's sensors are, and as its faulty sensors are), then
  the diagnosed leak's tank one-hot over the paper's faults 0-6 (0: none, which is what a
  controller sees before a delayed diagnosis reaches it). It takes the scenarios that this
  tells completely: no fault, one leak, and sensor faults beside them (their effect is in
  the levels). ``C130FuelFaults-v0`` takes every scenario: the six levels, then the diagnosed
  scenario's ``faults.features`` (42 floats; the faults known at the step).
- Reward: the paper's R(s, s') = sum(L') / 600 + 1 / (1 + D(s')), on the true levels.
- ``terminated``: the trial-end test (the fuel the working pumps can draw <= 5), as the
  plant's trials end.
- ``info``: ``true_levels``, ``imbalance`` (of the true levels), ``fault`` (the scenario,
  canonical), ``plant_seed``.

Options (constructor keywords, each overridable per episode in ``reset(options=...)``):
``fault`` (a scenario string or a paper number 0-6, or None: drawn from ``faults`` with
the environment's generator), ``faults``, ``noise_sigma``, ``noise_mode`` (sensor or
process), ``leak_constant`` and ``onset_step`` (for the faults that set none of their own),
``detection_delay`` and ``dt``. ``reset(seed=s)`` seeds the plant's noise with ``s`` exactly
as the plant node's ``seed`` parameter does, so with the same seed, scenario and actions an
episode equals the node's trial value for value.
"""
from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces

from . import faults as faults_module, model
from .plant import FuelPlant, NoiseSpec

ENV_ID = "C130Fuel-v0"
#: The same environment observing any scenario (``faults.features``).
SCENARIO_ENV_ID = "C130FuelFaults-v0"
N_FAULTS = model.N_TANKS + 1
OBSERVATIONS = ("paper", "scenario")
OPTIONS = ("fault", "faults", "noise_sigma", "noise_mode", "leak_constant", "onset_step",
           "detection_delay", "dt")


class C130FuelEnv(gymnasium.Env):
    metadata = {"render_modes": []}

    def __init__(self, fault=None, faults=tuple(range(N_FAULTS)),
                 noise_sigma: float = 0.0, noise_mode: str = "sensor",
                 leak_constant: float = model.DEFAULT_LEAK_CONSTANT, onset_step: int = 0,
                 detection_delay: int = 0, dt: float = 1.0, observe: str = "paper"):
        """``observe``: ``paper`` (C130Fuel-v0's observation) or ``scenario`` (C130FuelFaults-v0's)."""
        if observe not in OBSERVATIONS:
            raise ValueError(f"observe must be one of {OBSERVATIONS}, not {observe!r}")
        self.observe = observe
        self.defaults = {"fault": fault, "faults": tuple(faults), "noise_sigma": noise_sigma,
                         "noise_mode": noise_mode, "leak_constant": leak_constant,
                         "onset_step": onset_step, "detection_delay": detection_delay, "dt": dt}
        self.configure(self.defaults)
        self.action_space = spaces.Discrete(len(model.ACTIONS))
        size = N_FAULTS if observe == "paper" else faults_module.N_FEATURES
        self.observation_space = spaces.Box(-np.inf, np.inf, (model.N_TANKS + size,),
                                            dtype=np.float64)
        self.plant: FuelPlant | None = None

    def configure(self, options: dict) -> None:
        """Take ``options`` (``OPTIONS``) over the constructor's, as ``reset`` does; ValueError
        naming one it cannot run (the vector environment checks its options here)."""
        unknown = set(options) - set(OPTIONS)
        if unknown:
            raise ValueError(f"unknown option {sorted(unknown)[0]!r}; the options are "
                             + ", ".join(OPTIONS))
        self.options = {**self.defaults, **options}
        if not self.options["faults"]:
            raise ValueError("faults must not be empty")
        for fault in ([self.options["fault"]] if self.options["fault"] is not None else []) \
                + list(self.options["faults"]):
            self.scenario_of(fault)                           # refuses what it cannot run
        if self.options["detection_delay"] < 0:
            raise ValueError("detection_delay must be >= 0")
        self.noise = NoiseSpec(float(self.options["noise_sigma"]), self.options["noise_mode"])

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.configure(options or {})
        fault = self.options["fault"]
        if fault is None:
            faults = self.options["faults"]
            fault = faults[int(self.np_random.choice(len(faults)))]
        plant_seed = seed if seed is not None else int(self.np_random.integers(2**31 - 1))
        self.scenario = self.scenario_of(fault)
        self.told = self.scenario.delayed(int(self.options["detection_delay"]))
        self.plant = FuelPlant(noise=self.noise, plant_dt=float(self.options["dt"]),
                               scenario=self.scenario, seed=plant_seed)
        return self._observe(self.plant.measure()), self._info()

    def step(self, action):
        if self.plant is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not one of the 64 valve configurations")
        self.plant.step(model.ACTIONS[int(action)])
        reward = float(model.reward(self.plant.levels))
        return (self._observe(self.plant.measure()), reward, self.plant.done, False,
                self._info())

    def scenario_of(self, fault) -> model.Scenario:
        """The scenario ``fault`` names under the options (its leak constant and onset);
        ValueError for one this environment's observation cannot describe."""
        scenario = model.parse(fault, float(self.options["leak_constant"]),
                               int(self.options["onset_step"]))
        if self.observe == "paper" and not scenario.paper_dynamics:
            raise ValueError(f"{ENV_ID} tells a policy the paper's faults only (a leak's "
                             f"tank); {str(scenario)!r} needs {SCENARIO_ENV_ID}, whose "
                             "observation describes any scenario")
        return scenario

    def diagnosed(self) -> model.Scenario:
        """The scenario a controller has been told of at the current step."""
        return self.told.known_at(self.plant.step_index)

    def _observe(self, measured) -> np.ndarray:
        if self.observe == "paper":
            return observation(measured, self.diagnosed())
        return scenario_observation(measured, self.diagnosed())

    def _info(self) -> dict:
        return {"true_levels": self.plant.levels.copy(),
                "imbalance": float(model.imbalance(self.plant.levels)),
                "fault": str(self.scenario), "plant_seed": self.plant.seed}


def observation(measured, told) -> np.ndarray:
    """C130Fuel-v0's observation from a controller's view (measured levels and the
    diagnosed scenario, or its paper fault number): what a policy trained there is given
    when it runs as a controller."""
    number = told.paper_fault if isinstance(told, model.Scenario) else int(told)
    one_hot = np.zeros(N_FAULTS)
    one_hot[number] = 1.0
    return np.concatenate([np.asarray(measured, dtype=float), one_hot])


def scenario_observation(measured, told: model.Scenario) -> np.ndarray:
    """C130FuelFaults-v0's observation: measured levels and the diagnosed scenario's features."""
    return np.concatenate([np.asarray(measured, dtype=float), faults_module.features(told)])


for _id, _observe in ((ENV_ID, "paper"), (SCENARIO_ENV_ID, "scenario")):
    if _id not in gymnasium.registry:
        gymnasium.register(_id, entry_point=C130FuelEnv, max_episode_steps=10_000,
                           vector_entry_point="c130_fuel_sim.gym_vector:C130FuelVectorEnv",
                           kwargs={"observe": _observe})
