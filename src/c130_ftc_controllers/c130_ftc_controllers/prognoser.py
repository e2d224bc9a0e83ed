"""A prognoser: at every measurement, what is left of the trial under the running
controller (``shared/docs/model.md``, "What a prognosis predicts"): when it ends (the
engines can be fed no more, or the fuel is at the goal), the fuel stranded then, and when
a fault crosses its failure threshold, each with an uncertainty.

How, and why so:

- *Under the running controller* means with its decisions to come, which depend on states
  not yet reached. The prognoser keeps a *twin* of the controller: the same core, built
  from the registry with the running one's parameters, reset with the same trial seed and
  given what the running one is given at every step (the levels it is shown, the
  diagnosis it acts on), so its state (a learner's weights, a generator's draws) is the
  running controller's at every step, and the running one is never touched. A policy
  recorded from the controller's past decisions would miss every decision that depends on
  the state (one-step MPC switches its valves as the tanks drain).
- From each measurement it simulates the plant forward with the plant's own model, under
  the diagnosis it is told (the oracle's, or a diagnoser's verdict, as the controllers
  take it), substep by substep with the plant's own end test, command delay and the
  sensor faults the diagnosis names: the first control period with the twin's decision
  on this measurement (what the running controller decided), every later one with the
  twin's policy as it stands (``Controller.policy``: a learner's learning from here on is
  not foreseen) on what the controller would be shown then.
- The uncertainty is a small ensemble over what the prognoser cannot know: the true state
  behind a noisy reading (``L = y / g``, ``g ~ N(1, sigma)``: the sensor model inverted)
  and the noise to come (fresh sensor draws on what the controller is shown, or the
  authors' process noise on the state). With no noise the plant and the policies are
  deterministic, so a single member is the prediction, and with the true diagnosis it is
  the trial's own end (tested). Not sampled: the diagnosis itself (a diagnoser names one
  scenario; its candidates carry no onsets), so a threshold crossing, which follows from
  the diagnosed fault alone, has spread 0 until a diagnosis says how sure it is of a
  growth rate.
- Vectorised: the members step together through one model call a substep, and the
  controller's policy answers them all at once (one-step MPC: one model call for the
  members' 64 actions each; neural_rl: one look-ahead and one network pass, each member
  valued to the bit as it would be alone). Under neural_rl the network's arithmetic is
  most of a prognosis, and it cannot shrink without changing the values
  (docs/performance.md, "The prognoser").
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from c130_fuel_sim import faults, model, prognostics, protocol
from c130_fuel_sim.parameters import DIAGNOSIS_WAIT, Param, ParameterError
from c130_fuel_sim.plant import NOISE_MODES, NoiseSpec, substeps_per_period

from . import registry
from .closed_loop import ClosedLoopRun
from .controller import Controller, trial_seed

#: The most control periods a forward simulation takes (the in-process harness's bound).
MAX_PERIODS = 10_000
#: A drawn sensor gain is never below this when a reading is inverted (sigma near 1).
SMALLEST_GAIN = 0.05


def controller_parameters(text: str) -> dict:
    """The running controller's parameters from their YAML text (``{horizon: 2}``);
    ValueError unless it is a mapping of names."""
    try:
        values = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ValueError(f"not YAML ({err})") from None
    if values is None:
        return {}
    if not isinstance(values, dict) or not all(isinstance(k, str) for k in values):
        raise ValueError("not a mapping of parameter names to values")
    return values


#: The prognoser node's parameters (ROS-free, as every table). It takes the plant's time
#: (substep, control period, command delay) from each trial's start event.
PROGNOSER = (
    Param("controller", "mpc", "the controller running in the loop, by name (a plugin's "
          "too): the prognoser predicts under a twin of it"),
    Param("controller_parameters", "{}", "the running controller's parameters (its seed, "
          "dt, noise and its own), as its node was started with them: the twin is built "
          "from them", parse=controller_parameters,
          form="a YAML mapping, e.g. '{seed: 0, horizon: 2}'"),
    Param("measurement_topic", protocol.LEVELS, "the levels the running controller is shown: "
          f"the sensors' {protocol.LEVELS}, or the estimator node's "
          f"{protocol.ESTIMATED_LEVELS}", choices=(protocol.LEVELS, protocol.ESTIMATED_LEVELS)),
    Param("noise_sigma", 0.0, "sigma of the plant's multiplicative noise the prognoser "
          "assumes (a campaign sets the condition's)", bounds=(0.0, 1.0)),
    Param("noise_mode", "sensor", "sensor: noisy readings; process: noisy state (the "
          "authors' semantics)", choices=NOISE_MODES),
    Param("members", 8, "ensemble members of each prediction when there is noise (one "
          "without: the prediction is then exact)", bounds=(1, 1024)),
    Param("seed", 0, "seed of its draws; each trial reseeds with (seed, the plant's trial "
          "seed)", bounds=(0, 2**31 - 1)),
    DIAGNOSIS_WAIT,
)


@dataclass(frozen=True)
class PrognoserConfig:
    controller: str = "mpc"
    controller_parameters: tuple[tuple[str, Any], ...] = ()
    """The running controller's parameters by name (its seed among them)."""
    reads_sensors: bool = True
    """The running controller is shown the sensors' readings (not the estimator's)."""
    noise: NoiseSpec = NoiseSpec()
    members: int = 8
    seed: int = 0

    @classmethod
    def from_values(cls, values: dict) -> PrognoserConfig:
        """From the table's values; ParameterError for a controller the registry cannot
        build with those parameters."""
        config = cls(values["controller"],
                     tuple(sorted(controller_parameters(values["controller_parameters"])
                                  .items())),
                     values["measurement_topic"] == protocol.LEVELS,
                     NoiseSpec(values["noise_sigma"], values["noise_mode"]),
                     values["members"], values["seed"])
        config.twin()
        return config

    def twin(self) -> Controller:
        """A controller like the running one (ParameterError if none can be built)."""
        try:
            registry.spec(self.controller)
        except registry.UnknownController as err:
            raise ParameterError(f"parameter 'controller': {err}") from None
        try:
            return registry.build(self.controller, **dict(self.controller_parameters))
        except ValueError as err:
            raise ParameterError(f"parameter 'controller_parameters': {err}") from None

    @property
    def controller_seed(self) -> int:
        return int(dict(self.controller_parameters).get(
            "seed", registry.defaults(self.controller)["seed"]))


@dataclass(frozen=True)
class Timing:
    """The plant's time, as a trial's start event gives it."""

    plant_dt: float = 1.0
    control_period: float = 1.0
    command_delay: float = 0.0


@dataclass(frozen=True)
class Prognosis:
    """What is predicted at one measurement (times from the trial's start)."""

    end_time: float
    end_time_std: float
    stranded_fuel: float
    stranded_fuel_std: float
    threshold_time: float
    threshold_time_std: float
    decision_ms: float = float("nan")

    def channels(self) -> list[float]:
        """Its values in ``protocol.PROGNOSIS_CHANNELS`` order."""
        return [getattr(self, name) for name in protocol.PROGNOSIS_CHANNELS]


class Prognoser:
    """One trial's prognoses: ``start`` at its beginning, then ``observe`` each
    measurement in step order (the final one included)."""

    def __init__(self, config: PrognoserConfig = PrognoserConfig()):
        self.config = config
        self.twin = config.twin()
        self.start(Timing(), 0)

    def start(self, timing: Timing, plant_seed: int) -> None:
        """A new trial: the twin reset as the running controller resets, the draws seeded
        from the plant's trial seed (the same in both transports)."""
        self.timing = timing
        self.substeps = substeps_per_period(timing.plant_dt, timing.control_period)
        self.twin = self.config.twin()
        self.twin.reset(trial_seed(self.config.controller_seed, plant_seed))
        self.rng = np.random.default_rng([self.config.seed, int(plant_seed)])
        self.refused: bool | None = None  # known at the first measurement
        self.commands: list[tuple[float, np.ndarray]] = []  # (due, valves) of each
        self.expected: np.ndarray | None = None  # the levels predicted at the next reading

    def observe(self, shown: npt.ArrayLike, held: npt.ArrayLike, step: int, now: float,
                told: faults.Scenario) -> Prognosis | None:
        """The prognosis at the measurement of ``step`` (taken at time ``now``): ``shown``
        is what the running controller was shown, ``held`` the valves the plant stepped
        with to reach it, ``told`` the diagnosis the controller acts on. None for a trial
        the controller refuses (it takes no step)."""
        started = time.perf_counter()
        if self.refused is None:
            self.refused = bool(self.twin.refusal(told))
        if self.refused:
            return None
        if told != self.twin.diagnosis:
            self.twin.diagnose(told)
        shown = np.asarray(shown, dtype=float)
        decision = self.twin.act(shown, step).valves
        members = self._members(self._levels(shown, now, told))
        # the commands still to apply: those decided before that no substep started before
        # now has applied (a command delay), then this one
        applied_by = now - self.timing.plant_dt + faults.TIME_TOLERANCE
        queue = [(due, np.broadcast_to(valves, members.shape)) for due, valves
                 in self.commands if due > applied_by]
        self.commands.append((self._due(now), decision))
        queue.append((self.commands[-1][0], np.broadcast_to(decision, members.shape)))
        ends, stranded = self._simulate(members, np.asarray(held, dtype=float), queue, shown,
                                        step, now, told)
        end_time = float(np.mean(ends))
        threshold = prognostics.crossing_time(told, end_time, self.timing.plant_dt,
                                              self.timing.control_period)
        return Prognosis(end_time, float(np.std(ends)), float(np.mean(stranded)),
                         float(np.std(stranded)), threshold,
                         0.0 if threshold == threshold else float("nan"),
                         (time.perf_counter() - started) * 1e3)

    def _due(self, decided: float) -> float:
        """When a command decided at ``decided`` applies (the plant's rule: its delay
        after, never before the command decided before it)."""
        return max([decided + self.timing.command_delay, *(d for d, _ in self.commands[-1:])])

    def _levels(self, shown: np.ndarray, now: float, told: faults.Scenario) -> np.ndarray:
        """The levels behind what the controller is shown, but for the sensor noise: the
        readings with the diagnosed sensor faults taken off (a bias subtracted; where the
        reading says nothing, a stuck sensor or a negative bias read as 0, the tank as the
        last prediction had it). An estimator's estimates are taken as they are (it takes
        a diagnosed fault off itself)."""
        levels = shown.copy()
        if not self.config.reads_sensors:
            return levels
        for fault in told.sensing():
            i = fault.index
            if now + faults.TIME_TOLERANCE < fault.onset:
                continue
            if fault.kind == "sensor_bias" and levels[i] > 0:
                levels[i] = max(0.0, levels[i] - fault.value)
            elif self.expected is not None:
                levels[i] = self.expected[i]
            elif fault.kind == "sensor_bias":
                levels[i] = 0.0  # read as 0 with nothing predicted: as low as can be
        return levels

    def _members(self, levels: np.ndarray) -> np.ndarray:
        """(M, 6) states the true one may be, given the levels read through noise."""
        noise = self.config.noise
        if noise.sigma == 0 or noise.mode != "sensor":
            return levels[None, :].copy()
        gains = self.rng.normal(1.0, noise.sigma, (self.config.members, model.N_TANKS))
        return levels / np.maximum(gains, SMALLEST_GAIN)

    def _reading(self, levels: np.ndarray, at: float, told: faults.Scenario,
                 held: dict[int, np.ndarray]) -> np.ndarray:
        """What the controller would be shown of ``levels`` at ``at``: the sensors' noisy
        readings and the diagnosed sensor faults (a controller on the estimator's
        estimates is shown the levels: the estimator takes a diagnosed fault off)."""
        if not self.config.reads_sensors:
            return levels
        noise = self.config.noise
        reading = levels * self.rng.normal(1.0, noise.sigma, levels.shape) \
            if noise.mode == "sensor" and noise.sigma > 0 else levels.copy()
        for fault in told.sensing():
            if at + faults.TIME_TOLERANCE < fault.onset:
                continue
            i = fault.index
            if fault.kind == "sensor_bias":
                reading[:, i] = np.maximum(0.0, reading[:, i] + fault.value)
            else:  # stuck: its reading at the onset, for the rest of the trial
                reading[:, i] = held.setdefault(i, reading[:, i].copy())
        return reading

    def _simulate(self, levels: np.ndarray, held: np.ndarray, queue: list[tuple[float, np.ndarray]],
                  shown: np.ndarray, step: int, now: float,
                  told: faults.Scenario) -> tuple[np.ndarray, np.ndarray]:
        """Each member's end time and stranded fuel: the plant's substeps from ``now`` by
        ``FuelPlant``'s rules (the valves ``held`` until a command of ``queue``, (due,
        valves) in order, applies from the first substep starting at or after its due
        time; the end test after every substep, under the effects of the time reached)."""
        plant_dt, noise = self.timing.plant_dt, self.config.noise
        valves = np.broadcast_to(held, levels.shape)
        # a stuck sensor the diagnosis names repeats what the controller is shown now
        stuck = {f.index: np.full(len(levels), shown[f.index]) for f in told.sensing()
                 if f.kind == "sensor_stuck" and now + faults.TIME_TOLERANCE >= f.onset}
        substep = round(now / plant_dt)
        effects = told.effects(now)
        ended = model.is_terminal(levels, effects) if step > 0 \
            else np.zeros(len(levels), dtype=bool)
        ends = np.where(ended, now, np.nan)
        next_reading, last = substep + self.substeps, substep + MAX_PERIODS * self.substeps
        self.expected = None
        while substep < last:
            going = ~ended
            if not going.any():
                break
            at = substep * plant_dt
            if substep % self.substeps == 0 and at > now + faults.TIME_TOLERANCE:
                actions = self.twin.policy(self._reading(levels, at, told, stuck),
                                           substep // self.substeps, self.rng)
                queue.append((max(at + self.timing.command_delay, queue[-1][0]) if queue
                              else at + self.timing.command_delay, model.ACTIONS[actions]))
            while queue and queue[0][0] <= at + faults.TIME_TOLERANCE:
                valves = queue.pop(0)[1]
            whole = going.all()
            stepped = model.step(levels if whole else levels[going],
                                 valves if whole else valves[going], effects, plant_dt)
            if noise.mode == "process" and noise.sigma > 0:
                stepped = np.maximum(stepped * self.rng.normal(1.0, noise.sigma,
                                                               stepped.shape), 0.0)
            if whole:
                levels = stepped
            else:
                levels[going] = stepped
            substep += 1
            effects = told.effects(substep * plant_dt)
            done = going & model.is_terminal(levels, effects)
            if done.any():
                ends[done], ended = substep * plant_dt, ended | done
            if substep == next_reading:
                self.expected = levels.mean(axis=0)
        return ends, model.total_fuel(levels)


def told_at_each_step(run: ClosedLoopRun, told: faults.Scenario,
                      wait: bool = False) -> list[faults.Scenario]:
    """The diagnosis the controller of an in-process trial acted on at each measurement:
    the oracle's ``told`` throughout, or a diagnoser's verdict on the step before (its
    first at the trial's start), or on the step itself when the loop ``wait``s for it, as
    the graph's nodes take them."""
    steps = len(run.shown_levels)
    if run.diagnoses:
        return [run.diagnoses[k + wait].scenario for k in range(steps)]
    return [told] * steps


def follow_run(prognoser: Prognoser, run: ClosedLoopRun, told: list[faults.Scenario],
               plant_seed: int, command_delay: float = 0.0) -> list[Prognosis]:
    """The prognoses of an in-process trial, measurement by measurement, as the prognoser
    node makes them from the graph's topics: what the controller was shown, the valves
    the plant stepped with to reach each measurement, the diagnosis of each step."""
    per_period = round(run.control_period / run.plant_dt)
    prognoser.start(Timing(run.plant_dt, run.control_period, command_delay), plant_seed)
    found = []
    last = len(run.valves)
    for k, shown in enumerate(run.shown_levels):
        substep = min(k * per_period, last)
        held = run.valves[substep - 1] if substep else np.zeros(model.N_TANKS)
        prognosis = prognoser.observe(shown, held, k, substep * run.plant_dt, told[k])
        if prognosis is None:
            return []
        found.append(prognosis)
    return found
