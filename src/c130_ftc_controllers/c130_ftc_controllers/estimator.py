"""A state estimator for the tank levels: an extended Kalman filter on the plant's own model.

What a control engineer would put between the sensors and a controller. It knows:

- the model (``model.step``) in the plant's substeps of ``dt``, the valves the plant
  applied in each of them, the diagnosis the controllers get (each fault from its
  effective time on, model.md "Time": a leak or failed pump in the model from the first
  substep that starts at or after it, stuck valves forced, and a diagnosed sensor fault
  in every measurement taken at or after it: a stuck sensor is left out, so the model
  carries its tank's level, and a bias is taken off);
- the initial fuel load: a trial starts with every tank full, as an aircraft knows what
  it was fuelled with, so the prior is exact (``initial_std`` 0) unless told otherwise;
- the sensor noise model of the plant, multiplicative: ``z_i = L_i g_i`` with
  ``g_i ~ N(1, sigma)``, so ``z_i - L_i`` has zero mean and variance ``sigma^2 L_i^2``,
  which the filter takes as ``sigma^2 (x_i^2 + P_ii)`` at its estimate ``x`` (the
  expectation of ``L_i^2`` under its belief);
- the process noise of the authors' implementation, multiplicative after each step
  (variance ``(process_noise_sigma * f(x)_i)^2``; the paper's period only), and
  ``model_error_std``: an absolute standard deviation over one time unit for what the
  model cannot know, an undiagnosed leak above all (a leak drains 1/8 of a tank a time
  unit before its diagnosis arrives). A prediction over a span ``T`` (a control period)
  adds ``T`` times its variance, as a random walk would: the filter's trust in its model
  per unit time is the same at every period (the paper's is 1).

The model is piecewise affine in the levels (the pump order, the conduit and the leak are
linear between the points where a tank runs dry), so the Jacobian is exact almost
everywhere; it is taken by finite differences of a control period's substeps of
``model.step`` itself, so the filter can never drift from the plant's equations. With a correct, timely diagnosis and sensor noise
only, the model is exact and the filter could ignore the sensors entirely; the default
``model_error_std`` keeps it listening to them at a small price in noise (docs/beyond.md).

Why not filterpy or pykalman: the filter is fifteen lines of numpy on top of the model;
filterpy (unreleased since 2018) would add scipy and matplotlib to the default install
and pykalman is linear-Gaussian only; neither knows a state-dependent measurement noise
or the plant's model, which is all the work here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from c130_fuel_sim import faults, model
from c130_fuel_sim.parameters import DIAGNOSIS_WAIT, Param

from .trial_steps import substep_valves

#: The estimator node's parameters (ROS-free, as every table). It has no ``dt``: it takes
#: the plant's substep from each trial's start event, so it cannot predict another plant,
#: and each measurement's time from the substeps it is handed the valves of.
ESTIMATOR = (
    Param("sensor_noise_sigma", 0.0, "sigma of the multiplicative sensor gain N(1, sigma) "
          "the filter assumes (a campaign sets the condition's)", bounds=(0.0, 1.0)),
    Param("process_noise_sigma", 0.0, "sigma of the multiplicative process noise after each "
          "step (the authors' implementation; a campaign sets the condition's)",
          bounds=(0.0, 1.0)),
    Param("model_error_std", 0.05, "absolute standard deviation over one time unit of what "
          "the model does not know (an undiagnosed leak), in level units; a control period "
          "of T adds T times its variance", bounds=(0.0, 100.0)),
    Param("initial_std", 0.0, "standard deviation of the initial load about full tanks "
          "(0: the fuel load is known)", bounds=(0.0, 100.0)),
    Param("outlier_gate", 5.0, "a reading this many standard deviations from the prediction "
          "means the model has failed for its tank (an undiagnosed fault): the filter then "
          "takes that tank from the sensor (0: never)", bounds=(0.0, 100.0)),
    DIAGNOSIS_WAIT,
)

#: Step of the finite differences that give the model's Jacobian.
_JACOBIAN_STEP = 1e-6
#: Below this (level units) no surprise counts, whatever the variances: floating point.
_SURPRISE_FLOOR = 1e-6


@dataclass(frozen=True)
class EstimatorConfig:
    dt: float = 1.0
    """The plant's substep (``plant_dt``)."""
    sensor_noise_sigma: float = 0.0
    process_noise_sigma: float = 0.0
    model_error_std: float = 0.05
    initial_std: float = 0.0
    outlier_gate: float = 5.0

    @classmethod
    def from_values(cls, values: dict, dt: float) -> EstimatorConfig:
        # (diagnosis_wait is the node's: when it estimates, not how)
        return cls(dt=dt, **{p.name: values[p.name] for p in ESTIMATOR
                             if p is not DIAGNOSIS_WAIT})


class LevelEstimator:
    """One trial's estimate: ``reset`` at its start, ``diagnose`` as the controllers are
    told, then ``estimate`` for each measurement in step order."""

    def __init__(self, config: EstimatorConfig = EstimatorConfig()):
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.mean = model.initial_levels()
        self.cov = np.eye(model.N_TANKS) * self.config.initial_std ** 2
        self.step_index: int | None = None
        self.substep = 0  # the plant's substeps up to the last estimate: its time / dt
        self.diagnosis: model.Scenario = model.NO_FAULT
        self.distrusted: set = set()  # the faults whose tank it has stopped believing
        self.history: list[tuple[np.ndarray, np.ndarray, int]] = []

    def diagnose(self, scenario: model.Scenario) -> None:
        """The scenario as the controllers know it, each fault from its onset on. Told
        mid-trial (a diagnoser's finding, whose onsets lie in the past), the filter runs
        the trial's measurements again under it: the estimate is then the one it would
        have made had it known from those onsets (a stuck sensor's readings left out
        since it stuck, not fused until it was found)."""
        seen, self.history = self.history, []
        self.reset()
        self.diagnosis = scenario
        for measured, valves, step in seen:
            self.estimate(measured, valves, step)

    def estimate(self, measured: npt.ArrayLike, applied_valves: npt.ArrayLike,
                 step_index: int) -> np.ndarray:
        """The levels at ``step_index`` given its measurement and the valves applied in
        each substep since the last estimate (``trial_steps.substep_valves``: several
        periods' if steps were missed). The first call of a trial corrects the prior of
        full tanks; one at a step k > 0 (a filter started late) is taken to come after k
        periods as long as this one's valves."""
        valves = substep_valves(applied_valves)
        if self.step_index is None:
            self.substep = step_index * len(valves)
        else:
            if step_index <= self.step_index:
                raise ValueError(f"step {step_index} is not after step {self.step_index}")
            self._predict(valves)
        self.history.append((np.asarray(measured, dtype=float), valves, step_index))
        self._correct(np.asarray(measured, dtype=float), self.substep * self.config.dt)
        self.step_index = step_index
        return self.mean.copy()

    def _predict(self, valves: np.ndarray) -> None:
        """From the last estimate through the substeps of ``valves`` (one row each), each
        under the diagnosis's effects at its start."""
        dt = self.config.dt
        points = self.mean + np.vstack([np.zeros(model.N_TANKS),
                                        np.eye(model.N_TANKS) * _JACOBIAN_STEP])
        for applied in valves:
            points = model.step(points, applied, self.diagnosis.effects(self.substep * dt), dt)
            self.substep += 1
        jacobian = (points[1:] - points[0]).T / _JACOBIAN_STEP
        self.mean = points[0]
        noise = self.config.model_error_std ** 2 * (len(valves) * dt) \
            + (self.config.process_noise_sigma * self.mean) ** 2
        now = self.substep * dt
        for fault in self.diagnosis.faults:
            if fault.kind in ("leak", "pump_failure") \
                    and 0 < fault.onset <= now + faults.TIME_TOLERANCE \
                    and fault not in self.distrusted:
                # a diagnosis after the start, late or found: the tank has leaked (or kept
                # its fuel) since some unknown earlier time, so the model's belief of its
                # level is worth nothing; the sensors say how much (once, at the first
                # prediction that knows the fault: the period into its onset, or the next
                # one where the fault is told after it)
                noise[fault.index] += self.mean[fault.index] ** 2
                self.distrusted.add(fault)
        self.cov = jacobian @ self.cov @ jacobian.T + np.diag(noise)

    def _sensed(self, measured: np.ndarray, time: float) -> tuple[np.ndarray, np.ndarray]:
        """(the measurement taken at ``time`` with diagnosed biases taken off, which
        sensors to use): a stuck sensor tells nothing, nor a biased one that reads 0 (its
        reading was cut). A drifting sensor's bias is taken off as far as it has grown at
        the measurement."""
        used = np.ones(model.N_TANKS, dtype=bool)
        for fault in self.diagnosis.sensing():
            if time + faults.TIME_TOLERANCE < fault.onset:
                continue
            if fault.kind == "sensor_stuck" or measured[fault.index] <= 0.0:
                used[fault.index] = False
            else:
                measured = measured.copy()
                measured[fault.index] -= faults.effective(fault, time)
        return measured, used

    def _correct(self, measured: np.ndarray, time: float) -> None:
        measured, used = self._sensed(measured, time)
        sensor = np.diag(self.config.sensor_noise_sigma ** 2
                         * (self.mean ** 2 + np.diag(self.cov)))
        gate = self.config.outlier_gate
        if gate > 0:
            # A surprise no noise explains: the model failed for that tank (a fault not
            # diagnosed yet), so its prediction is worth no more than the surprise itself.
            surprise = measured - self.mean
            failed = used & (np.abs(surprise) > _SURPRISE_FLOOR) & (
                surprise ** 2 > gate ** 2 * (np.diag(self.cov) + np.diag(sensor)))
            if failed.any():
                self.cov[failed, failed] += surprise[failed] ** 2
                sensor = np.diag(self.config.sensor_noise_sigma ** 2
                                 * (self.mean ** 2 + np.diag(self.cov)))
        if used.all():
            gain = self.cov @ np.linalg.pinv(self.cov + sensor)
        else:  # the update from the sensors in use: K = P H' (H (P + R) H')^+ H
            gain = np.zeros((model.N_TANKS, model.N_TANKS))
            gain[:, used] = self.cov[:, used] @ np.linalg.pinv(
                (self.cov + sensor)[np.ix_(used, used)])
        keep = np.eye(model.N_TANKS) - gain
        self.mean = np.maximum(self.mean + gain @ (measured - self.mean), 0.0)
        # Joseph form: stays symmetric and positive semi-definite whatever the gain
        self.cov = keep @ self.cov @ keep.T + gain @ sensor @ gain.T
