"""The simulated aircraft: true state, fault scenario and noise, with no ROS in it.

``FuelPlant`` is what the plant node owns and what tests and in-process campaigns step
directly, so a trial through DDS and a trial in-process draw the same random numbers in
the same order and produce the same trajectory.

Time (model.md, "Time: substeps, control periods and delays"): the plant takes substeps
of ``plant_dt`` and is measured every ``control_period`` (a whole multiple of it), holding
the applied valves between commands. A command decided on the measurement at ``t_k``
applies from the first substep that starts at or after the time it is given (``t_k`` plus
the command delay and any charged compute; the previous command holds until then), in the
order the commands were decided. With both at 1 and no delay this is the paper's model,
one substep a decision, bit for bit.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from . import model
from .faults import TIME_TOLERANCE
from .fuel_system import NOISE_MODES, NoiseSpec  # noqa: F401  (re-exported)


def substeps_per_period(plant_dt: float, control_period: float) -> int:
    """How many substeps a control period holds; ValueError unless it is a whole multiple
    of ``plant_dt`` (to the time tolerance)."""
    count = round(control_period / plant_dt)
    if count < 1 or abs(count * plant_dt - control_period) > TIME_TOLERANCE * max(
            1.0, control_period):
        raise ValueError(f"control_period {control_period!r} is not a whole multiple of "
                         f"plant_dt {plant_dt!r}")
    return count


@dataclass
class Applied:
    """What became of one command."""

    decided: float
    """The time of the measurement it answers."""
    due: float
    """The time it was to apply from (``decided`` plus its delay)."""
    applied: float | None = None
    """The start of the first substep it applied in (None: the trial ended first)."""
    charged: float = 0.0
    """The compute it was charged (sim time, part of its delay)."""


@dataclass
class FuelPlant:
    """One trial at a time of the six-tank system.

    ``step_index`` counts the control periods of the trial (the measurements after the
    first), ``substep`` its substeps; ``levels`` are the true levels, ``valves`` the
    configuration applied in the last substep (a stuck valve's true position follows from
    the scenario), ``series`` the true levels at every substep from the start, and
    ``commands`` what became of each command.
    """

    noise: NoiseSpec = field(default_factory=NoiseSpec)
    plant_dt: float = 1.0
    scenario: model.Scenario = model.NO_FAULT
    seed: int = 0
    control_period: float | None = None
    """A whole multiple of ``plant_dt`` (None or 0: ``plant_dt``, the paper's one substep)."""
    period: float = field(init=False)
    """The control period in effect."""

    def __post_init__(self) -> None:
        self.period = self.control_period or self.plant_dt
        self.substeps = substeps_per_period(self.plant_dt, self.period)
        if self.noise.mode == "process" and self.noise.sigma > 0 and (
                self.plant_dt != 1.0 or self.substeps != 1):
            raise ValueError("process noise (the authors' semantics) is defined at the "
                             "paper's period only: plant_dt = control_period = 1")
        self.reset(self.seed, self.scenario)

    def reset(self, seed: int, scenario: model.Scenario | None = None) -> None:
        """Tanks full, valves closed, noise generator reseeded: a new trial."""
        self.seed = int(seed)
        if scenario is not None:
            self.scenario = model.parse(scenario)
        self.rng = np.random.default_rng(self.seed)
        self.levels = model.initial_levels()
        self.valves = np.zeros(model.N_TANKS)
        self.substep = 0
        self.series = [self.levels.copy()]
        self.valve_series: list[np.ndarray] = []  # the valves applied in each substep
        self.commands: list[Applied] = []
        self._pending: list[tuple[Applied, np.ndarray]] = []
        self._stuck_readings: dict[int, float] = {}

    @property
    def time(self) -> float:
        """Sim time of the current state: its substep's end."""
        return self.substep * self.plant_dt

    @property
    def step_index(self) -> int:
        """The control periods taken (the last of a trial may be short)."""
        return -(-self.substep // self.substeps)

    @property
    def at_measurement(self) -> bool:
        """Whether the current state is one the sensors measure: a control period's end,
        or the trial's (its last period may be short)."""
        return self.substep % self.substeps == 0 or self.done

    @property
    def done(self) -> bool:
        """The trial-end test: no fuel the working pumps can draw is left above 5."""
        return bool(model.is_terminal(self.levels, self.scenario.effects(self.time)))

    def _gain(self) -> np.ndarray:
        return self.rng.normal(1.0, self.noise.sigma, model.N_TANKS)

    def health(self) -> list[float]:
        """The true effective magnitudes of its faults now (``Scenario.health``, on the
        channels ``scenario.health_channels()``): the ground truth of wear."""
        return self.scenario.health(self.time)

    def measure(self) -> np.ndarray:
        """What the level sensors publish now: the noisy reading (drawn in sensor mode
        only), then the scenario's sensor faults. Call it once per measurement, in order
        (a stuck sensor keeps its reading at its onset)."""
        if self.noise.mode == "sensor" and self.noise.sigma > 0:
            reading = self.levels * self._gain()
        else:
            reading = self.levels.copy()
        return self.scenario.measure(reading, self.time, self._stuck_readings)

    def command(self, valves: npt.ArrayLike, delay: float = 0.0, decided: float | None = None,
                charged: float = 0.0) -> Applied:
        """The command ``valves``, decided on the measurement at ``decided`` (default: now),
        to apply ``delay`` (time: the command delay, plus ``charged`` compute) later, never
        before now nor before the command decided before it; it applies from the first
        substep that starts at or after that."""
        decided = self.time if decided is None else decided
        due = max(decided + delay + charged, self.time, *(c.due for c in self.commands[-1:]))
        command = Applied(decided, due, charged=charged)
        self.commands.append(command)
        self._pending.append((command, np.asarray(valves, dtype=float).copy()))
        return command

    def step(self, valves: npt.ArrayLike, delay: float = 0.0, charged: float = 0.0) -> np.ndarray:
        """The command ``valves`` decided on the measurement of now (``command``), then the
        rest of the control period; returns the true levels at its end, or at the substep
        that ended the trial."""
        if self.done:
            raise RuntimeError("the trial has ended; reset the plant first")
        self.command(valves, delay, charged=charged)
        self.advance((self.step_index + 1) * self.substeps)
        return self.levels.copy()

    def advance(self, end: int) -> None:
        """The substeps up to substep ``end`` (or the trial's end), the applied valves held
        but where a pending command falls due: in lockstep to the period's end, in
        realtime one substep a tick."""
        while self.substep < end and not self.done:
            self._substeps(end)

    def _substeps(self, end: int) -> None:
        """From now, the substeps up to the next change (an onset, a command's due time,
        the period's ``end``; the next substep while a fault grows) with the applied valves
        held."""
        now = self.time
        while self._pending and self._pending[0][0].due <= now + TIME_TOLERANCE:
            command, self.valves = self._pending.pop(0)
            command.applied = now
        change = end
        if self._pending:  # the next command applies from the first substep after it
            due = self._pending[0][0].due
            change = min(change, self.substep + max(1, int(np.ceil(
                (due - now) / self.plant_dt - TIME_TOLERANCE))))
        onsets = [t for t in self.scenario.acting_onsets if t > now + TIME_TOLERANCE]
        if self.scenario.ramping(now):
            change = min(change, self.substep + 1)
        elif onsets:
            change = min(change, self.substep + max(1, int(np.ceil(
                (onsets[0] - now) / self.plant_dt - TIME_TOLERANCE))))
        effects = self.scenario.effects(now)
        if self.noise.mode == "process" and self.noise.sigma > 0:  # one substep a period
            self.levels = np.maximum(model.step(self.levels, self.valves, effects,
                                                self.plant_dt) * self._gain(), 0.0)
            self.substep += 1
            self.series.append(self.levels.copy())
            self.valve_series.append(self.valves)
            return
        states = np.empty((change - self.substep, model.N_TANKS))
        taken = model.segment(self.levels, np.asarray(self.valves, dtype=float), effects,
                              self.plant_dt, states)
        self.series.extend(states[:taken])
        self.valve_series.extend([self.valves] * taken)
        self.levels = states[taken - 1].copy()
        self.substep += taken


def run_trial(plant: FuelPlant, policy: Callable[[np.ndarray, int], npt.ArrayLike],
              max_steps: int = 10_000, delay: float = 0.0,
              charged: Callable[[], float] = lambda: 0.0) -> dict[str, np.ndarray]:
    """Close the loop in-process: ``policy(measured_levels, step_index) -> valves``, each
    command applying ``delay`` after its measurement, plus the compute ``charged()``
    charges it (asked after the policy answers).

    Returns the true levels and the applied valves at every substep, and the measured
    levels at every measurement but the last: the same record a trial through the ROS
    graph leaves in its bag.
    """
    measured = []
    while not plant.done and plant.step_index < max_steps:
        measured.append(plant.measure())
        action = np.asarray(policy(measured[-1], plant.step_index), dtype=float)
        plant.step(action, delay, charged())
    return {
        "true_levels": np.array(plant.series),
        "measured_levels": np.array(measured).reshape(-1, model.N_TANKS),
        "valves": np.array(plant.valve_series).reshape(-1, model.N_TANKS),
    }
