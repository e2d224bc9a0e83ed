"""The Gymnasium environment for N trials at once: ``gymnasium.make_vec("C130Fuel-v0",
num_envs=N)`` (its ``vector_entry_point``; also for ``C130FuelFaults-v0``), with Gymnasium's
vector conventions: the next-step autoreset (the step after a trial ends returns the next
trial's first observation, reward 0), infos as arrays with their ``_name`` masks.

Each sub-environment is the single environment (``gym_env.C130FuelEnv``) with the same
seed, step for step: ``reset(seed=s)`` seeds sub-environment i with ``s + i`` as
``SyncVectorEnv`` does, each draws its scenarios and plant seeds from a generator of its
own as the single one does from its ``np_random``, and each trial's noise comes from a
generator seeded with the trial's plant seed; in time (``plant_dt``, ``control_period``,
``command_delay``) too, a step a control period, truncation after ``max_episode_steps``
of them. A step, restarts included, is one call of
compiled code over the N trials (``gym_env._step_all``), the single environment's own
(``_advance``, ``_observe``) with the generators as ``rng`` rows: a restart draws and
seeds as numpy would, in a fraction of a microsecond. The step's outputs are filled into
buffers made once, and returned as copies (as Stable-Baselines3's ``DummyVecEnv`` does).
"""
from __future__ import annotations

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import rng
from .gym_env import C130FuelEnv, _start_all, _step_all, trial_state, with_queue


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
        #: each sub-environment's generator of faults and plant seeds, an ``rng`` row
        self.generators = np.stack([rng.state_of(seeding.np_random()[0])
                                    for _ in range(num_envs)])
        self.state = trial_state(num_envs)
        self.plant_seeds = np.zeros(num_envs, dtype=np.int64)
        self.names = np.empty(num_envs, dtype=object)
        self.done = np.zeros(num_envs, dtype=bool)  # the trials the next step restarts
        self._obs = np.empty((num_envs, *self.template.observation_shape))
        self._reward, self._imbalance = np.empty(num_envs), np.empty(num_envs)
        self._terminated = np.zeros(num_envs, dtype=bool)
        self._truncated = np.zeros(num_envs, dtype=bool)
        self._kinds_names: np.ndarray | None = None  # the reset's Kinds.names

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
        self.state = with_queue(self.state, self.template.queue)
        self.kinds, given = self.template.kinds, np.full(n, -1)
        self._draws = len(self.kinds.names)  # 1 for a fixed fault: integers(1) draws none
        if each is not None:
            chosen = {f: k for k, f in enumerate(dict.fromkeys(f for f in each if f is not None),
                                                 start=self._draws)}
            base = list(self.template.options["faults"]) \
                if self.template.options["fault"] is None else [self.template.options["fault"]]
            self.kinds = self.template.kinds_of(base + list(chosen))
            given = np.array([-1 if f is None else chosen[f] for f in each])
        seeds = [None] * n if seed is None else (
            [seed + i for i in range(n)] if isinstance(seed, int) else list(seed))
        seeded = np.zeros(n, dtype=bool)
        for i in range(n):
            own = seeds[i]
            if own is not None:  # the generator and the noise both start at the seed
                row = rng.state_of(seeding.np_random(own)[0])
                self.generators[i], self.state[-1][i] = row, row
                self.plant_seeds[i], seeded[i] = own, True
        _start_all(given, seeded, self._draws, self.generators, self.plant_seeds,
                   *self.template.physics, *self.state, *self.kinds.arrays, self._obs,
                   self._imbalance)
        self._kinds_names = np.array(self.kinds.names, dtype=object)
        self.names[:] = self._kinds_names[self.state[2]]
        self.done[:] = False
        return self._obs.copy(), self._info()

    def step(self, actions):
        if self._kinds_names is None:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,) or not np.can_cast(actions.dtype, np.int64) \
                or not _step_all(actions.astype(np.int64, copy=False), self.max_episode_steps,
                                 self._draws, self.generators, self.plant_seeds, self.done,
                                 *self.template.physics, *self.state, *self.kinds.arrays,
                                 self._obs, self._reward, self._terminated, self._truncated,
                                 self._imbalance):
            raise ValueError(f"actions {actions!r} are not {self.num_envs} of the 64 valve "
                             "configurations")
        restarted = np.flatnonzero(self.state[1] == 0)
        if len(restarted):
            self.names[restarted] = self._kinds_names[self.state[2][restarted]]
        return (self._obs.copy(), self._reward.copy(), self._terminated.copy(),
                self._truncated.copy(), self._info())

    def _info(self) -> dict:
        every = np.ones(self.num_envs, dtype=bool)
        return {"true_levels": self.state[0].copy(), "_true_levels": every,
                "imbalance": self._imbalance.copy(), "_imbalance": every,
                "fault": self.names.copy(), "_fault": every,
                "plant_seed": self.plant_seeds.copy(), "_plant_seed": every}
