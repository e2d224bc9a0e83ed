"""The simulated aircraft: true state, fault scenario and noise, with no ROS in it.

``FuelPlant`` is what the plant node owns and what tests and in-process campaigns step
directly, so a trial through DDS and a trial in-process draw the same random numbers in
the same order and produce the same trajectory.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import model
from .fuel_system import NOISE_MODES, NoiseSpec  # noqa: F401  (re-exported)


@dataclass
class FuelPlant:
    """One trial at a time of the six-tank system.

    ``step_index`` counts steps within the trial; ``levels`` are the true levels and
    ``valves`` the configuration commanded in the step that produced them (a stuck valve's
    true position follows from the scenario).
    """

    noise: NoiseSpec = field(default_factory=NoiseSpec)
    dt: float = 1.0
    scenario: model.Scenario = model.NO_FAULT
    seed: int = 0

    def __post_init__(self):
        self.reset(self.seed, self.scenario)

    def reset(self, seed: int, scenario: model.Scenario | None = None) -> None:
        """Tanks full, valves closed, noise generator reseeded: a new trial."""
        self.seed = int(seed)
        if scenario is not None:
            self.scenario = model.parse(scenario)
        self.rng = np.random.default_rng(self.seed)
        self.levels = model.initial_levels()
        self.valves = np.zeros(model.N_TANKS)
        self.step_index = 0
        self._stuck_readings: dict[int, float] = {}

    @property
    def done(self) -> bool:
        """The trial-end test: no fuel the working pumps can draw is left above 5."""
        return bool(model.is_terminal(self.levels, self.scenario.effects(self.step_index)))

    def _gain(self) -> np.ndarray:
        return self.rng.normal(1.0, self.noise.sigma, model.N_TANKS)

    def measure(self) -> np.ndarray:
        """What the level sensors publish now: the noisy reading (drawn in sensor mode
        only), then the scenario's sensor faults. Call it once per state, in step order
        (a stuck sensor keeps its reading of the onset step)."""
        if self.noise.mode == "sensor" and self.noise.sigma > 0:
            reading = self.levels * self._gain()
        else:
            reading = self.levels.copy()
        return self.scenario.measure(reading, self.step_index, self._stuck_readings)

    def step(self, valves) -> np.ndarray:
        """Apply the commanded ``valves`` for one step of ``dt`` (the scenario's stuck
        valves are forced in the model); returns the new true levels."""
        if self.done:
            raise RuntimeError("the trial has ended; reset the plant first")
        self.valves = np.asarray(valves, dtype=float).copy()
        nxt = model.step(self.levels, self.valves, self.scenario.effects(self.step_index),
                         self.dt)
        if self.noise.mode == "process" and self.noise.sigma > 0:
            nxt = np.maximum(nxt * self._gain(), 0.0)
        self.levels = nxt
        self.step_index += 1
        return self.levels.copy()


def run_trial(plant: FuelPlant, policy, max_steps: int = 10_000) -> dict[str, np.ndarray]:
    """Close the loop in-process: ``policy(measured_levels, step_index) -> valves``.

    Returns the true-level, measured-level and valve series, the same shape of record a
    trial through the ROS graph leaves in its bag.
    """
    true_levels, measured, valves = [plant.levels.copy()], [], []
    while not plant.done and plant.step_index < max_steps:
        measured.append(plant.measure())
        action = np.asarray(policy(measured[-1], plant.step_index), dtype=float)
        valves.append(action)
        true_levels.append(plant.step(action))
    return {
        "true_levels": np.array(true_levels),
        "measured_levels": np.array(measured).reshape(-1, model.N_TANKS),
        "valves": np.array(valves).reshape(-1, model.N_TANKS),
    }
