"""The Gymnasium environment for N trials at once, on the broadcasting model core:
``gymnasium.make_vec("C130Fuel-v0", num_envs=N)`` (its ``vector_entry_point``; also for
``C130FuelFaults-v0``), with Gymnasium's vector conventions: the next-step autoreset (the
step after a trial ends returns the next trial's first observation, reward 0), infos as
arrays with their ``_name`` masks.

Each sub-environment is the single environment (``gym_env.C130FuelEnv``) with the same
seed, step for step: ``reset(seed=s)`` seeds sub-environment i with ``s + i`` as
``SyncVectorEnv`` does, each draws its scenarios and plant seeds from a generator of its
own as the single one does, and each trial's noise comes from a generator seeded with the
trial's plant seed (``rng.reseed``: ``default_rng``'s state without its cost), drawn
ahead for the whole trial (numpy's normal draws are the same whether drawn six at a time
or all at once). The physics, the rewards and the end tests of
all N trials are one call each of the model's kernels.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import faults, model, rng
from .gym_env import C130FuelEnv, observation, scenario_observation


@dataclass(frozen=True)
class _Trial:
    """What a trial of one drawn fault is: the scenario, its name, when the observation's
    diagnosis part changes and what it says, whether its model changes mid-trial and
    whether it has a faulty sensor."""

    scenario: faults.Scenario
    name: str
    told_from: np.ndarray
    told_as: np.ndarray
    varying: bool
    sensing: bool


class C130FuelVectorEnv(VectorEnv):
    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, max_episode_steps: int = 10_000, **options):
        """``options``: the single environment's (``gym_env.OPTIONS`` and ``observe``)."""
        self.template = C130FuelEnv(**options)  # validates them and reads scenarios
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.single_action_space = self.template.action_space
        self.single_observation_space = self.template.observation_space
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.generators = [seeding.np_random()[0] for _ in range(num_envs)]
        self.prev_done = np.zeros(num_envs, dtype=bool)
        self.levels: np.ndarray | None = None

    # --- new trials ---------------------------------------------------------------------
    def _restart(self, indices, seeds=None, chosen=None) -> None:
        """New trials for the sub-environments ``indices``: each draws its fault and plant
        seed from its own generator as the single environment does (a ``seeds`` entry
        reseeds that generator and is the plant seed; a ``chosen`` entry is the fault),
        then every trial's noise stream starts at once (``rng.reseed``)."""
        options = self.template.options
        draws = options["faults"]
        plant_seeds = []
        for k, i in enumerate(indices):
            seed = None if seeds is None else seeds[k]
            if seed is not None:
                self.generators[i] = seeding.np_random(seed)[0]
            fault = options["fault"] if chosen is None or chosen[k] is None else chosen[k]
            if fault is None:
                # integers(n) draws what the single environment's choice(n) draws, 6x faster
                fault = draws[int(self.generators[i].integers(len(draws)))]
            plant_seed = seed if seed is not None else int(self.generators[i].integers(2**31 - 1))
            plant_seeds.append(plant_seed)
            trial = self._trial(fault)
            self.scenarios[i], self.names[i] = trial.scenario, trial.name
            self.held[i] = {}
            self.told_from[i], self.told_as[i] = trial.told_from, trial.told_as
            self.varying[i], self.sensing[i] = trial.varying, trial.sensing
            self.effects[i] = trial.scenario.effects(0)
        rng.reseed(self.plant_rngs, indices, plant_seeds)
        for i in indices:
            self.gains[i] = self._draw(self.plant_rngs[i], self.gains.shape[1])
        self.plant_seeds[indices] = plant_seeds
        self.levels[indices] = model.FULL_LEVEL
        self.steps[indices] = 0

    def _trial(self, fault) -> _Trial:
        """What a trial of ``fault`` is, worked out once per fault drawn."""
        if fault not in self._trials:
            scenario = self.template.scenario_of(fault)
            told = scenario.delayed(int(self.template.options["detection_delay"]))
            # what the observation says of the diagnosis, from each step a fault is known
            onsets = sorted({f.onset for f in told.faults})
            told_from = np.full(self.told_from.shape[1], np.iinfo(np.int64).max)
            told_from[:len(onsets)] = onsets
            told_as = np.zeros(self.told_as.shape[1:])
            for k, known in enumerate([told.known_at(-1)]
                                      + [told.known_at(onset) for onset in onsets]):
                told_as[k] = self._said(known)
            self._trials[fault] = _Trial(scenario, str(scenario), told_from, told_as,
                                         any(o > 0 for o in scenario.acting_onsets),
                                         bool(scenario.sensing()))
        return self._trials[fault]

    def _said(self, known: faults.Scenario) -> np.ndarray:
        """The diagnosis part of the observation for a scenario known as ``known``."""
        if self.template.observe == "paper":
            return observation(np.zeros(model.N_TANKS), known)[model.N_TANKS:]
        return scenario_observation(np.zeros(model.N_TANKS), known)[model.N_TANKS:]

    def _draw(self, generator, rows: int) -> np.ndarray:
        sigma = self.template.noise.sigma
        shape = (rows, model.N_TANKS)
        return generator.normal(1.0, sigma, shape) if sigma > 0 else np.ones(shape)

    def _grow(self) -> None:
        """More noise rows for every trial (one ran longer than was drawn for)."""
        extra = self.gains.shape[1]
        self.gains = np.concatenate(
            [self.gains, np.stack([self._draw(g, extra) for g in self.plant_rngs])], axis=1)

    # --- observing ----------------------------------------------------------------------
    def _measure(self, rows: np.ndarray) -> np.ndarray:
        """What the sensors publish for the trials ``rows`` (a boolean mask)."""
        idx = np.flatnonzero(rows)
        reading = self.levels[idx].copy()
        if self.template.noise.mode == "sensor" and self.template.noise.sigma > 0:
            reading *= self.gains[idx, self.steps[idx]]
        for j in np.flatnonzero(self.sensing[idx]):
            i = idx[j]
            reading[j] = self.scenarios[i].measure(reading[j], int(self.steps[i]), self.held[i])
        return reading

    def _observe(self, measured: np.ndarray) -> np.ndarray:
        """The observations: the readings, then what the diagnosis says at each step."""
        segment = (self.steps[:, None] >= self.told_from).sum(axis=1)
        return np.concatenate([measured, self.told_as[np.arange(self.num_envs), segment]],
                              axis=1)

    def _info(self) -> dict:
        every = np.ones(self.num_envs, dtype=bool)
        return {"true_levels": self.levels.copy(), "_true_levels": every,
                "imbalance": model.imbalance(self.levels), "_imbalance": every,
                "fault": self.names.copy(), "_fault": every,
                "plant_seed": self.plant_seeds.copy(), "_plant_seed": every}

    # --- the vector API -----------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        """As the single environment's, for each sub-environment: ``seed`` an int (sub-
        environment i takes seed + i) or one per sub-environment; ``options`` for all of
        them, but ``fault`` may be one per sub-environment (for this reset only, as the
        single environment's options hold for the reset they are given to)."""
        super().reset(seed=seed if isinstance(seed, int) else None)  # its own: an int
        n = self.num_envs
        options = dict(options or {})
        each = options.pop("fault") if isinstance(options.get("fault"), (list, tuple,
                                                                          np.ndarray)) else None
        if each is not None and len(each) != n:
            raise ValueError(f"fault: {len(each)} faults for {n} sub-environments")
        self.template.configure(options)
        seeds = [None] * n if seed is None else (
            [seed + i for i in range(n)] if isinstance(seed, int) else list(seed))
        rows = int(np.ceil(32.0 / float(self.template.options["dt"]))) + 2
        self.levels = np.empty((n, model.N_TANKS))
        self.steps = np.zeros(n, dtype=np.int64)
        self.gains = np.empty((n, rows, model.N_TANKS))
        self.effects = np.empty((n, len(faults.EFFECT_ROWS), model.N_TANKS))
        self.scenarios, self.plant_rngs = [None] * n, [None] * n
        self.plant_seeds = np.zeros(n, dtype=np.int64)
        self.names = np.empty(n, dtype=object)
        self.held = [None] * n
        self._trials: dict = {}
        # the diagnosis as observed: up to two faults a scenario with onsets of their own
        most = 1 + max(len(faults.parse(f).faults) for f in
                       [self.template.options["fault"] or 0, *self.template.options["faults"],
                        *(each if each is not None else [])])
        self.told_from = np.zeros((n, most), dtype=np.int64)
        self.told_as = np.zeros((n, most + 1, self.single_observation_space.shape[0]
                                 - model.N_TANKS))
        self.varying, self.sensing = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self._restart(list(range(n)), seeds, each)
        self.prev_done = np.zeros(n, dtype=bool)
        every = np.ones(n, dtype=bool)
        return self._observe(self._measure(every)), self._info()

    def step(self, actions):
        if self.levels is None:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions)
        if not self.action_space.contains(actions):
            raise ValueError(f"actions {actions!r} are not {self.num_envs} of the 64 valve "
                             "configurations")
        restart, going = self.prev_done, ~self.prev_done
        if restart.any():  # the next-step autoreset
            self._restart(np.flatnonzero(restart).tolist())
        dt = float(self.template.options["dt"])
        for i in np.flatnonzero(going & self.varying):  # a fault starting mid-trial
            self.effects[i] = self.scenarios[i].effects(int(self.steps[i]))
        nxt = model.step(self.levels, model.ACTIONS[actions], self.effects, dt)
        if self.steps.max() + 1 >= self.gains.shape[1]:
            self._grow()
        noise = self.template.noise
        if noise.mode == "process" and noise.sigma > 0:
            nxt = np.maximum(nxt * self.gains[np.arange(self.num_envs), self.steps], 0.0)
        self.levels[going] = nxt[going]
        self.steps[going] += 1
        for i in np.flatnonzero(going & self.varying):
            self.effects[i] = self.scenarios[i].effects(int(self.steps[i]))
        reward = np.where(going, model.reward(self.levels), 0.0)
        terminated = going & model.is_terminal(self.levels, self.effects)
        truncated = going & ~terminated & (self.steps >= self.max_episode_steps)
        self.prev_done = terminated | truncated
        every = np.ones(self.num_envs, dtype=bool)
        return self._observe(self._measure(every)), reward, terminated, truncated, self._info()
