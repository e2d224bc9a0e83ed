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
``detection_delay`` (control periods), and time (model.md, "Time"): ``plant_dt`` (``dt``, its
older name; default 1), ``control_period`` (a whole multiple of ``plant_dt``; None or 0:
``plant_dt``) and ``command_delay`` (time, default 0). A step is a control period: the
action is the command decided on the step's observation, it applies from the first substep
that starts at or after its time plus ``command_delay`` (the command before it holds until
then, all valves closed before the first), the plant takes the period's substeps with the
applied valves held and the end test after each (a trial's last step may be short), and the
observation, the reward (R of the state reached) and ``info`` are those of the period's end.
Process noise is defined at the paper's period only (``plant_dt`` = period = 1). A value the
plant would refuse is refused with a ValueError naming the option. ``reset(seed=s)`` seeds
the plant's noise with ``s`` exactly as the plant node's ``seed`` parameter does, so with
the same seed, scenario, options and actions an episode equals the node's trial value for
value.

A step is one call of compiled code (``_advance`` and ``_observe``, which the vector
environment runs for all its trials): the plant's own substeps (``model.state_period``, a
span of them with the valves and effects held), the
plant's noise drawn from numpy's PCG64 compiled (``rng``, the stream ``default_rng(seed)``
gives the plant), the scenario's sensor faults, the reward and the end test, the same
doubles ``FuelPlant`` computes (``test_gym_golden``, and the plant's trial in
``test_gym_env``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import gymnasium
import numpy as np
from gymnasium import spaces
from numba import njit

from . import faults as faults_module, model, rng
from .fuel_system import NoiseSpec
from .model import state_imbalance, state_is_terminal, state_period, state_reward, state_step
from .plant import substeps_per_period

ENV_ID = "C130Fuel-v0"
#: The same environment observing any scenario (``faults.features``).
SCENARIO_ENV_ID = "C130FuelFaults-v0"
N_FAULTS = model.N_TANKS + 1
OBSERVATIONS = ("paper", "scenario")
OPTIONS = ("fault", "faults", "noise_sigma", "noise_mode", "leak_constant", "onset_step",
           "detection_delay", "plant_dt", "control_period", "command_delay")
#: options' older names: ``dt`` was the step's duration when a step was one substep
FORMER_NAMES = {"dt": "plant_dt"}
#: A seed the compiled seeding takes (``rng.seed``); the plant's others go through numpy.
_SEEDS_COMPILED = 2**32
#: action types ``Discrete.contains`` takes whenever they are in range (Python's and
#: numpy's ints, what ``action_space.sample()`` gives): checked without it
_PLAIN_ACTIONS = (int, np.int64)
#: the single environment's plant seeds: ``np_random.integers(2**31 - 1)``
_PLANT_SEEDS = 2**31 - 1
_BIAS, _STUCK = 1, 2  # a tank's sensor fault in Kinds.sensor_kind (0: none)
_NEVER = np.iinfo(np.int64).max


class Kinds(NamedTuple):
    """The trials a reset may start, one kind per fault it may draw or be given, worked
    out once per configuration: the scenario, its canonical name and the scenario a
    controller is told, and ``arrays``, what the compiled step reads of each kind: the
    steps its effects change (``onsets``, padded with never) and the effects before and
    from each one; the steps the observed diagnosis changes and what it says from each;
    per tank its sensor fault (0, bias or stuck), magnitude and onset."""

    names: tuple[str, ...]
    scenarios: tuple[model.Scenario, ...]
    told: tuple[model.Scenario, ...]
    arrays: tuple[np.ndarray, ...]


class TrialView:
    """The single environment's trial under ``FuelPlant``'s names, read from the compiled
    state: what code written against the environment's plant reads
    (``closed_loop.run_in_env`` reads ``step_index``)."""

    def __init__(self, env: C130FuelEnv):
        self._env = env
        self._substeps = env.physics[4]

    @property
    def levels(self) -> np.ndarray:
        return self._env.state[0][0].copy()

    @property
    def step_index(self) -> int:
        """The control periods taken (the last of a trial may be short)."""
        return -(-int(self._env.state[1][0]) // self._substeps)

    @property
    def seed(self) -> int:
        return self._env.plant_seed


def trial_state(n: int, queue: int = 2) -> tuple[np.ndarray, ...]:
    """The compiled state of ``n`` trials: levels, substep, kind, stuck sensors' held
    readings and whether each holds one, the commands of the last ``queue`` control
    periods (the delayed ones not yet applied among them; by period, modulo ``queue``), and
    the noise generator (an ``rng`` row)."""
    return (np.empty((n, model.N_TANKS)), np.zeros(n, dtype=np.int64),
            np.zeros(n, dtype=np.int64), np.zeros((n, model.N_TANKS)),
            np.zeros((n, model.N_TANKS), dtype=bool), np.zeros((n, queue), dtype=np.int64),
            np.zeros((n, rng.STATE_WORDS), dtype=np.uint64))


def with_queue(state: tuple[np.ndarray, ...], queue: int) -> tuple[np.ndarray, ...]:
    """``state`` with room for the commands of ``queue`` periods (a new trial's state)."""
    if state[5].shape[1] == queue:
        return state
    return (*state[:5], np.zeros((len(state[5]), queue), dtype=np.int64), state[6])


def _renamed(options: dict) -> dict:
    """``options`` under their names (``FORMER_NAMES``); ValueError where both names of one
    are given, unequal."""
    for former, name in FORMER_NAMES.items():
        if former in options:
            options = dict(options)
            value = options.pop(former)
            if options.setdefault(name, value) != value:
                raise ValueError(f"{former} is {name}'s older name: give one of them")
    return options


class C130FuelEnv(gymnasium.Env):
    metadata = {"render_modes": []}

    def __init__(self, fault=None, faults=tuple(range(N_FAULTS)),
                 noise_sigma: float = 0.0, noise_mode: str = "sensor",
                 leak_constant: float = model.DEFAULT_LEAK_CONSTANT, onset_step: int = 0,
                 detection_delay: int = 0, dt: float | None = None, observe: str = "paper",
                 plant_dt: float | None = None, control_period: float | None = None,
                 command_delay: float = 0.0):
        """``observe``: ``paper`` (C130Fuel-v0's observation) or ``scenario`` (C130FuelFaults-v0's)."""
        if observe not in OBSERVATIONS:
            raise ValueError(f"observe must be one of {OBSERVATIONS}, not {observe!r}")
        self.observe = observe
        self.action_space = spaces.Discrete(len(model.ACTIONS))
        size = N_FAULTS if observe == "paper" else faults_module.N_FEATURES
        self.observation_shape = (model.N_TANKS + size,)
        self.observation_space = spaces.Box(-np.inf, np.inf, self.observation_shape,
                                            dtype=np.float64)
        self.defaults = {"fault": fault, "faults": tuple(faults), "noise_sigma": noise_sigma,
                         "noise_mode": noise_mode, "leak_constant": leak_constant,
                         "onset_step": onset_step, "detection_delay": detection_delay,
                         "plant_dt": 1.0, "control_period": control_period,
                         "command_delay": command_delay,
                         **_renamed({name: value for name, value in
                                     (("dt", dt), ("plant_dt", plant_dt)) if value is not None})}
        self._configured: tuple | None = None  # the defaults' configuration, once made
        self.configure({})
        self.state = trial_state(1, self.queue)
        self.plant: TrialView | None = None
        self.ended = False

    def configure(self, options: dict) -> None:
        """Take ``options`` (``OPTIONS``) over the constructor's, as ``reset`` does; ValueError
        naming one it cannot run (the vector environment checks its options here)."""
        if not options and self._configured is not None:
            self.options, self.noise, self.kinds, self.physics, self.queue = self._configured
            return
        options = _renamed(options)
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
        plant_dt = float(self.options["plant_dt"])
        if not plant_dt > 0:
            raise ValueError(f"plant_dt must be positive, not {plant_dt!r}")
        substeps = substeps_per_period(plant_dt,
                                       float(self.options["control_period"] or plant_dt))
        delay = float(self.options["command_delay"])
        if not delay >= 0:
            raise ValueError(f"command_delay must be >= 0, not {delay!r}")
        self.noise = NoiseSpec(float(self.options["noise_sigma"]), self.options["noise_mode"])
        if self.noise.mode == "process" and self.noise.sigma > 0 and (
                plant_dt != 1.0 or substeps != 1):
            raise ValueError("noise_mode process (the authors' semantics) is defined at the "
                             "paper's period only: plant_dt = control_period = 1")
        noisy = self.noise.sigma > 0
        #: the substeps a command waits: from the substep its measurement ends to the
        #: first that starts at or after the measurement's time plus the delay
        lag = max(0, math.ceil(delay / plant_dt - faults_module.TIME_TOLERANCE))
        #: what the compiled step takes of the options: plant_dt, sigma, whether the
        #: sensors or the process are noisy, the substeps of a period and a command's lag
        self.physics = (plant_dt, self.noise.sigma, noisy and self.noise.mode == "sensor",
                        noisy and self.noise.mode == "process", substeps, lag)
        self.queue = lag // substeps + 2  # the periods whose commands may not have applied
        fault = self.options["fault"]
        self.kinds = self.kinds_of(list(self.options["faults"]) if fault is None else [fault])
        if not options:
            self._configured = (self.options, self.noise, self.kinds, self.physics,
                                self.queue)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.configure(options or {})
        kind = 0 if self.options["fault"] is not None else \
            int(self.np_random.integers(len(self.kinds.names)))  # as choice(n) draws
        plant_seed = seed if seed is not None else int(self.np_random.integers(_PLANT_SEEDS))
        self.scenario, self.told = self.kinds.scenarios[kind], self.kinds.told[kind]
        self.state = with_queue(self.state, self.queue)
        self.plant_seed, self.plant = plant_seed, TrialView(self)
        if plant_seed >= _SEEDS_COMPILED:
            self.state[-1][0] = rng.state_of(np.random.default_rng(plant_seed))
        obs = np.empty(self.observation_shape)
        self.ended = _start_one(kind, plant_seed if plant_seed < _SEEDS_COMPILED else -1,
                                *self.physics, *self.state, *self.kinds.arrays, obs)
        return obs, self._info(float(state_imbalance(self.state[0][0])))

    def step(self, action):
        if self.plant is None:
            raise RuntimeError("call reset() before step()")
        if not (type(action) in _PLAIN_ACTIONS and 0 <= action < len(model.ACTIONS)) \
                and not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not one of the 64 valve configurations")
        if self.ended:
            raise RuntimeError("the trial has ended; reset the plant first")
        obs = np.empty(self.observation_shape)
        reward, self.ended, imbalance = _step_one(int(action), *self.physics, *self.state,
                                                  *self.kinds.arrays, obs)
        return obs, reward, self.ended, False, self._info(imbalance)

    def scenario_of(self, fault) -> model.Scenario:
        """The scenario ``fault`` names under the options (its leak constant and onset);
        ValueError for one this environment's observation cannot describe, or that grows."""
        scenario = model.parse(fault, float(self.options["leak_constant"]),
                               int(self.options["onset_step"]))
        if scenario.grows:
            raise ValueError(f"{str(scenario)!r}: the environments step each fault at its "
                             "full magnitude from its onset; a fault that grows (ramp) runs "
                             "in the plant (closed_loop.simulate, a campaign)")
        if self.observe == "paper" and not scenario.paper_dynamics:
            raise ValueError(f"{ENV_ID} tells a policy the paper's faults only (a leak's "
                             f"tank); {str(scenario)!r} needs {SCENARIO_ENV_ID}, whose "
                             "observation describes any scenario")
        return scenario

    def kinds_of(self, faults) -> Kinds:
        """The ``Kinds`` of ``faults`` under the options."""
        scenarios = [self.scenario_of(fault) for fault in faults]
        plant_dt, substeps = self.physics[0], self.physics[4]
        told = [s.delayed(int(self.options["detection_delay"]) * substeps * plant_dt)
                for s in scenarios]
        count, width = len(scenarios), self.observation_shape[0] - model.N_TANKS
        acting = max([1] + [len(s.acting_onsets) for s in scenarios])
        onsets = np.full((count, acting), _NEVER)
        effects = np.empty((count, acting + 1, len(faults_module.EFFECT_ROWS), model.N_TANKS))
        said = max([1] + [len({f.onset for f in t.faults}) for t in told])
        told_from = np.full((count, said), _NEVER)
        told_as = np.zeros((count, said + 1, width))
        sensor_kind = np.zeros((count, model.N_TANKS), dtype=np.int64)
        sensor_value = np.zeros((count, model.N_TANKS))
        sensor_onset = np.zeros((count, model.N_TANKS), dtype=np.int64)

        def step_of(onset: float) -> int:
            """The first substep that starts at or after a time (onsets are times)."""
            return math.ceil(onset / plant_dt - faults_module.TIME_TOLERANCE)
        for n, (scenario, known) in enumerate(zip(scenarios, told)):
            effects[n, 0] = model.NOMINAL_EFFECTS
            for j, onset in enumerate(scenario.acting_onsets):
                onsets[n, j], effects[n, j + 1] = step_of(onset), scenario.effects(onset)
            changes = sorted({step_of(f.onset) for f in known.faults})
            told_from[n, :len(changes)] = changes
            for j, step in enumerate([-1, *changes]):
                told_as[n, j] = self._said(known.known_at(step * plant_dt))
            for fault in scenario.sensing():
                sensor_kind[n, fault.index] = _BIAS if fault.kind == "sensor_bias" else _STUCK
                sensor_value[n, fault.index] = fault.magnitude or 0.0
                sensor_onset[n, fault.index] = step_of(fault.onset)
        return Kinds(tuple(map(str, scenarios)), tuple(scenarios), tuple(told),
                     (onsets, effects, told_from, told_as, sensor_kind, sensor_value,
                      sensor_onset))

    def _said(self, known: model.Scenario) -> np.ndarray:
        """The diagnosis part of the observation for a scenario known as ``known``."""
        if self.observe == "paper":
            return observation(np.zeros(model.N_TANKS), known)[model.N_TANKS:]
        return scenario_observation(np.zeros(model.N_TANKS), known)[model.N_TANKS:]

    def diagnosed(self) -> model.Scenario:
        """The scenario a controller has been told of at the current step."""
        return self.told.known_at(int(self.state[1][0]) * self.physics[0])

    def _info(self, imbalance: float) -> dict:
        return {"true_levels": self.state[0][0].copy(), "imbalance": imbalance,
                "fault": self.kinds.names[int(self.state[2][0])],
                "plant_seed": self.plant_seed}


# --- the compiled trials ---------------------------------------------------------------
# One trial (the single environment) or N (the vector one, ``gym_vector``): ``physics``
# is (plant_dt, sigma, sensor noise, process noise, substeps a period, a command's lag in
# substeps), ``state`` ``trial_state``'s arrays and ``kinds`` ``Kinds.arrays``; ``k`` is a
# trial's row; ``steps`` count substeps (onsets are in substeps too). Every kernel lives in this module:
# numba's cache knows a kernel's own file only, and a kernel holds the helpers it calls
# (``rng``'s and ``model``'s too: an edit there needs the cached kernels deleted).

@njit(cache=True, inline="always")
def _segment_of(k, steps, kind, onsets) -> int:
    """Which of its spans between onsets trial ``k``'s next substep is in."""
    segment = 0
    while segment < onsets.shape[1] and onsets[kind[k], segment] <= steps[k]:
        segment += 1
    return segment


@njit(cache=True, inline="always")
def _effects_at(k, steps, kind, onsets, effects):
    """The effects of the substep taken from trial ``k``'s state (``Scenario.effects``)."""
    return effects[kind[k], _segment_of(k, steps, kind, onsets)]


@njit(cache=True, inline="always")
def _begin(k, trial_kind, plant_seed, levels, steps, kind, holding, noise) -> None:
    """A new trial in row ``k``: tanks full, the noise generator ``default_rng(plant_seed)``
    (left as it is for ``plant_seed`` -1, set by numpy)."""
    kind[k], steps[k] = trial_kind, 0
    levels[k] = model.FULL_LEVEL
    holding[k] = False
    if plant_seed >= 0:
        rng.seed(noise, k, plant_seed)


@njit(cache=True, inline="always")
def _is_over(k, levels, steps, kind, onsets, effects) -> bool:
    return state_is_terminal(levels[k],
                             _effects_at(k, steps, kind, onsets, effects)[model.PUMP])


@njit(cache=True, inline="always")
def _advance(k, action, dt, sigma, process, substeps, lag, levels, steps, kind, commands,
             noise, onsets, effects, scratch) -> None:
    """``FuelPlant.step``: the command ``action`` decided now, then the control period's
    substeps in spans with the applied command and the effects held (the plant's
    ``model.state_period``), each span to the next change (a command falling due, an
    onset) or the trial's end; with process noise (one substep a period) the noise after
    it (numpy's ``np.maximum(next * gain, 0.0)``, NaN and all)."""
    queue = commands.shape[1]
    commands[k, steps[k] // substeps % queue] = action
    end = steps[k] + substeps
    while True:
        if steps[k] < lag:  # all valves closed before the first command applies
            applied, change = 0, lag
        else:
            decided = (steps[k] - lag) // substeps
            applied, change = commands[k, decided % queue], (decided + 1) * substeps + lag
        segment = _segment_of(k, steps, kind, onsets)
        if segment < onsets.shape[1]:
            change = min(change, onsets[kind[k], segment])
        count, taken = min(change, end) - steps[k], 1
        if count == 1:  # the paper's period: the substep itself, without the span's copy
            state_step(levels[k], model.ACTIONS[applied], effects[kind[k], segment], dt,
                       scratch)
        else:
            taken = state_period(levels[k], model.ACTIONS[applied], effects[kind[k], segment],
                                 dt, count, scratch)
        if process:
            rng.normals(noise, k, 1.0, sigma, levels[k])  # the gains, where the state was
            for i in range(model.N_TANKS):
                value = scratch[i] * levels[k, i]
                levels[k, i] = value if value > 0.0 or value != value else 0.0
        else:
            for i in range(model.N_TANKS):  # a slice assignment takes twice as long
                levels[k, i] = scratch[i]
        steps[k] += taken
        if taken < count or steps[k] == end or _is_over(k, levels, steps, kind, onsets,
                                                        effects):
            return


@njit(cache=True, inline="always")
def _observe(k, sigma, sensor, levels, steps, kind, held, holding, noise, told_from,
             told_as, sensor_kind, sensor_value, sensor_onset, out) -> None:
    """The observation of trial ``k``'s state into ``out``: ``FuelPlant.measure`` (the
    sensor noise, then ``Scenario.measure``'s sensor faults), then the diagnosis as told
    at the step."""
    trial, step = kind[k], steps[k]
    if sensor:
        rng.normals(noise, k, 1.0, sigma, out[:model.N_TANKS])
    for i in range(model.N_TANKS):
        reading = levels[k, i] * out[i] if sensor else levels[k, i]
        if sensor_kind[trial, i] != 0 and step >= sensor_onset[trial, i]:
            if sensor_kind[trial, i] == _BIAS:
                reading = reading + sensor_value[trial, i]
                reading = reading if reading > 0.0 else 0.0   # Python's max(0.0, reading)
            else:
                if not holding[k, i]:
                    held[k, i], holding[k, i] = reading, True
                reading = held[k, i]
        out[i] = reading
    segment = 0
    while segment < told_from.shape[1] and told_from[trial, segment] <= step:
        segment += 1
    for i in range(told_as.shape[2]):  # a slice assignment takes twice as long
        out[model.N_TANKS + i] = told_as[trial, segment, i]


@njit(cache=True)
def _start_one(trial_kind, plant_seed, dt, sigma, sensor, process, substeps, lag, levels,
               steps, kind, held, holding, commands, noise, onsets, effects, told_from,
               told_as, sensor_kind, sensor_value, sensor_onset, out) -> bool:
    """The single environment's reset: a new trial and its first observation; whether it
    is already over (no working pump)."""
    _begin(0, trial_kind, plant_seed, levels, steps, kind, holding, noise)
    _observe(0, sigma, sensor, levels, steps, kind, held, holding, noise, told_from, told_as,
             sensor_kind, sensor_value, sensor_onset, out)
    return _is_over(0, levels, steps, kind, onsets, effects)


@njit(cache=True)
def _step_one(action, dt, sigma, sensor, process, substeps, lag, levels, steps, kind, held,
              holding, commands, noise, onsets, effects, told_from, told_as, sensor_kind,
              sensor_value, sensor_onset, out):
    """The single environment's step: (reward, terminated, imbalance), the observation
    into ``out``."""
    _advance(0, action, dt, sigma, process, substeps, lag, levels, steps, kind, commands,
             noise, onsets, effects, np.empty(model.N_TANKS))
    _observe(0, sigma, sensor, levels, steps, kind, held, holding, noise, told_from, told_as,
             sensor_kind, sensor_value, sensor_onset, out)
    return (state_reward(levels[0]), _is_over(0, levels, steps, kind, onsets, effects),
            state_imbalance(levels[0]))


@njit(cache=True, inline="always")
def _start(k, given, seeded, draws, generators, plant_seeds, levels, steps, kind, holding,
           noise) -> None:
    """A new trial for sub-environment ``k`` as the single environment's reset starts one:
    the kind ``given`` (-1: drawn from the first ``draws`` kinds), then the plant seed
    drawn, unless ``seeded`` (its seed and noise generator are set already)."""
    trial_kind = given if given >= 0 else rng.integers(generators, k, draws)
    plant_seed = -1
    if not seeded:
        plant_seed = int(rng.integers(generators, k, _PLANT_SEEDS))
        plant_seeds[k] = plant_seed
    _begin(k, trial_kind, plant_seed, levels, steps, kind, holding, noise)


@njit(cache=True)
def _start_all(given, seeded, draws, generators, plant_seeds, dt, sigma, sensor, process,
               substeps, lag, levels, steps, kind, held, holding, commands, noise, onsets,
               effects, told_from, told_as, sensor_kind, sensor_value, sensor_onset, obs,
               imbalance) -> None:
    """The vector reset: every sub-environment's new trial and its first observation."""
    for k in range(len(given)):
        _start(k, given[k], seeded[k], draws, generators, plant_seeds, levels, steps, kind,
               holding, noise)
        _observe(k, sigma, sensor, levels, steps, kind, held, holding, noise, told_from,
                 told_as, sensor_kind, sensor_value, sensor_onset, obs[k])
        imbalance[k] = state_imbalance(levels[k])


@njit(cache=True)
def _step_all(actions, max_steps, draws, generators, plant_seeds, done, dt, sigma, sensor,
              process, substeps, lag, levels, steps, kind, held, holding, commands, noise,
              onsets, effects, told_from, told_as, sensor_kind, sensor_value, sensor_onset,
              obs, reward, terminated, truncated, imbalance) -> bool:
    """One step of every sub-environment, the next-step autoreset for those ``done``;
    False, with nothing changed, if an action is not one of the 64."""
    for k in range(len(actions)):
        if actions[k] < 0 or actions[k] >= len(model.ACTIONS):
            return False
    scratch = np.empty(model.N_TANKS)
    for k in range(len(actions)):
        if done[k]:
            _start(k, -1, False, draws, generators, plant_seeds, levels, steps, kind,
                   holding, noise)
            reward[k], terminated[k], truncated[k] = 0.0, False, False
        else:
            _advance(k, actions[k], dt, sigma, process, substeps, lag, levels, steps, kind,
                     commands, noise, onsets, effects, scratch)
            reward[k] = state_reward(levels[k])
            terminated[k] = _is_over(k, levels, steps, kind, onsets, effects)
            periods = (steps[k] + substeps - 1) // substeps  # the last may be short
            truncated[k] = not terminated[k] and periods >= max_steps
        _observe(k, sigma, sensor, levels, steps, kind, held, holding, noise, told_from,
                 told_as, sensor_kind, sensor_value, sensor_onset, obs[k])
        imbalance[k] = state_imbalance(levels[k])
        done[k] = terminated[k] or truncated[k]
    return True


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


for _id, _observe_as in ((ENV_ID, "paper"), (SCENARIO_ENV_ID, "scenario")):
    if _id not in gymnasium.registry:
        gymnasium.register(_id, entry_point="c130_fuel_sim.gym_env:C130FuelEnv", max_episode_steps=10_000,
                           vector_entry_point="c130_fuel_sim.gym_vector:C130FuelVectorEnv",
                           kwargs={"observe": _observe_as})
