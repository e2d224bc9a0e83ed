"""The fuel system as a Gymnasium environment, for training learning controllers on the
same model core the plant node steps: ``gymnasium.make("C130Fuel-v0")`` once this module
is imported (or ``gymnasium.make("c130_fuel_sim.gym_env:C130Fuel-v0")``, which imports it).

- Action: ``Discrete(64)``, the project's numbering (``model.ACTIONS``: V1 the high bit).
- Observation: what a controller node is told, 13 floats: the six measured levels (noisy
  as the plant's sensors are), then the diagnosed fault one-hot over 0-6 (0: none, which
  is what a controller sees before a delayed diagnosis reaches it).
- Reward: the paper's R(s, s') = sum(L') / 600 + 1 / (1 + D(s')), on the true levels.
- ``terminated``: the trial-end test (total fuel <= 5), as the plant's trials end.
- ``info``: ``true_levels``, ``imbalance`` (of the true levels), ``fault``, ``plant_seed``.

Options (constructor keywords, each overridable per episode in ``reset(options=...)``):
``fault`` (0-6, or None: drawn from ``faults`` with the environment's generator),
``faults``, ``noise_sigma``, ``noise_mode`` (sensor or process), ``leak_constant``,
``onset_step``, ``detection_delay`` and ``dt``. ``reset(seed=s)`` seeds the plant's noise
with ``s`` exactly as the plant node's ``seed`` parameter does, so with the same seed,
fault and actions an episode equals the node's trial value for value.
"""
from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces

from . import model
from .plant import FuelPlant, NoiseSpec

ENV_ID = "C130Fuel-v0"
N_FAULTS = model.N_TANKS + 1
OPTIONS = ("fault", "faults", "noise_sigma", "noise_mode", "leak_constant", "onset_step",
           "detection_delay", "dt")


class C130FuelEnv(gymnasium.Env):
    metadata = {"render_modes": []}

    def __init__(self, fault: int | None = None, faults=tuple(range(N_FAULTS)),
                 noise_sigma: float = 0.0, noise_mode: str = "sensor",
                 leak_constant: float = model.DEFAULT_LEAK_CONSTANT, onset_step: int = 0,
                 detection_delay: int = 0, dt: float = 1.0):
        self.defaults = {"fault": fault, "faults": tuple(faults), "noise_sigma": noise_sigma,
                         "noise_mode": noise_mode, "leak_constant": leak_constant,
                         "onset_step": onset_step, "detection_delay": detection_delay, "dt": dt}
        self._configure(self.defaults)
        self.action_space = spaces.Discrete(len(model.ACTIONS))
        self.observation_space = spaces.Box(-np.inf, np.inf, (model.N_TANKS + N_FAULTS,),
                                            dtype=np.float64)
        self.plant: FuelPlant | None = None

    def _configure(self, options: dict) -> None:
        unknown = set(options) - set(OPTIONS)
        if unknown:
            raise ValueError(f"unknown option {sorted(unknown)[0]!r}; the options are "
                             + ", ".join(OPTIONS))
        self.options = {**self.defaults, **options}
        if self.options["fault"] is not None:
            model.Leak(int(self.options["fault"]))            # refuses a fault outside 0-6
        if not self.options["faults"]:
            raise ValueError("faults must not be empty")
        if self.options["detection_delay"] < 0:
            raise ValueError("detection_delay must be >= 0")
        self.noise = NoiseSpec(float(self.options["noise_sigma"]), self.options["noise_mode"])

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._configure(options or {})
        fault = self.options["fault"]
        if fault is None:
            fault = int(self.np_random.choice(self.options["faults"]))
        plant_seed = seed if seed is not None else int(self.np_random.integers(2**31 - 1))
        self.leak = model.Leak(int(fault), float(self.options["leak_constant"]),
                               int(self.options["onset_step"]))
        self.plant = FuelPlant(noise=self.noise, dt=float(self.options["dt"]), leak=self.leak,
                               seed=plant_seed)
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

    def diagnosed_fault(self) -> int:
        """The fault a controller has been told of at the current step."""
        known = self.leak.onset_step + int(self.options["detection_delay"])
        return self.leak.fault if self.plant.step_index >= known else 0

    def _observe(self, measured) -> np.ndarray:
        return observation(measured, self.diagnosed_fault())

    def _info(self) -> dict:
        return {"true_levels": self.plant.levels.copy(),
                "imbalance": float(model.imbalance(self.plant.levels)),
                "fault": self.leak.fault, "plant_seed": self.plant.seed}


def observation(measured, diagnosed_fault: int) -> np.ndarray:
    """The environment's observation from a controller's view (measured levels and the
    diagnosed fault): what a policy trained here is given when it runs as a controller."""
    told = np.zeros(N_FAULTS)
    told[diagnosed_fault] = 1.0
    return np.concatenate([np.asarray(measured, dtype=float), told])


if ENV_ID not in gymnasium.registry:
    gymnasium.register(ENV_ID, entry_point=C130FuelEnv, max_episode_steps=10_000)
