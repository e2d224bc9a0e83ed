"""A model-based fault diagnoser: finds the fault scenario in the measurements, late and
sometimes wrong, instead of being told it (the fault injector's oracle).

It knows what the estimator knows (the nominal model, the valves the plant stepped with,
the sensor noise, the full tanks at the start) and nothing of the fault. Its method is a
bank of hypotheses tested sequentially, from the FDI literature (multiple-model adaptive
estimation with Page's CUSUM test on the likelihood ratio, for an unknown change time):

- The *base* is what it has announced so far (no fault at first). Every hypothesis is the
  base with one more fault (every kind on every free part of every component, the leak
  constant and the flow coefficient on a grid, a bias estimated), or the base with its
  last-announced fault replaced by another (how a wrong diagnosis is revised).
- Each hypothesis runs its own filter, a per-tank Kalman filter on the hypothesis's model
  predicting what its sensors read (a biased sensor ``y + b``, a stuck one its held
  reading), and scores each measurement by its likelihood. The whole bank is one compiled
  pass over the plant's own kernel (``model.state_step``) per measurement.
- Each hypothesis keeps a CUSUM of its log-likelihood ratio against the base, restarted
  (its filter reset to the base's) whenever it falls to 0, so its fault starts at the most
  likely onset. When the best one passes ``threshold`` (nats), its fault is announced (or
  the last announced fault is revised) and becomes part of the base; the bank is built
  anew for what may come next. That is how double faults are found: one, then the other.
- A sensor fault's magnitude (the bias, the held reading) is set by its first reading,
  which therefore tells nothing of it (it scores as the base does); the bias is then the
  mean of its residuals weighed by their inverse variances. (Scored at its estimate, a GLR, the first reading after
  any change fits a bias or a stuck sensor exactly, and they took leaks' onsets.)

The one threshold trades detection delay against false alarms (the report's figure). A
diagnosis decided from the measurement of step k is acted on from step k + 1; each fault
in it carries the onset the test estimated (the step it restarted at), so an estimator
told of it late can filter the trial again as if it had known.

Why not filterpy's ``MMAEFilterBank`` / ``IMMEstimator``: they run their filters one after
another in Python (here a bank of 85 to 170 hypotheses, at 30-50 us a filter a step,
against a closed loop of about 1 ms a step on two cores), and they know neither this
plant's model nor its multiplicative, state-dependent sensor noise. Here the bank is one
compiled pass, a few hundredths of a millisecond.
"""
from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from c130_fuel_sim import faults, model, protocol
from c130_fuel_sim.parameters import Param

#: Magnitudes the bank tries for the kinds that have one (a bias is estimated instead).
LEAK_CONSTANTS = (2.0, 4.0, 8.0, 16.0, 32.0)
FLOW_COEFFICIENTS = (0.1, 0.25, 0.5, 0.75)
#: A measurement's variance never goes below this (level units squared): exact data (no
#: noise) still has the last bits of floating point.
VARIANCE_FLOOR = 1e-8
#: How many candidates a diagnosis lists (the DX competitions' output), best first: their
#: probabilities are the bank's posterior weights, the prior (half on the base, half
#: shared by the alternatives) times exp(CUSUM) against the base's exp(0), normalised.
CANDIDATES = 5
#: Step of the finite differences that give the model's Jacobian.
_JACOBIAN_STEP = 1e-6
#: Sensor modes in the bank.
WORKING, BIASED, STUCK = 0, 1, 2
#: The most faults a diagnosis names: the single and double faults of the FDI literature
#: (and a bound on what a wrong first diagnosis can drag in after it).
MAX_FAULTS = 2
#: How many runners-up of an announcement are kept as the first of a pair that may replace
#: it: two faults at once can look, at first, like a third single one (a leak beside a
#: stuck sensor on the same side looks like a failed pump), and only a pair explains what
#: follows.
RUNNERS_UP = 3

#: The diagnoser node's parameters (ROS-free, as every table). It has no ``dt``: it takes
#: the plant's from each trial's start event.
DIAGNOSER = (
    Param("threshold", 12.0, "nats of log-likelihood ratio a fault's CUSUM must pass before "
          "it is announced: higher is later and with fewer false alarms", bounds=(0.1, 1e4)),
    Param("sensor_noise_sigma", 0.0, "sigma of the multiplicative sensor gain N(1, sigma) "
          "the diagnoser assumes (a campaign sets the condition's)", bounds=(0.0, 1.0)),
    Param("model_error_std", 0.05, "absolute standard deviation per step of what the model "
          "does not know, in level units", bounds=(1e-4, 100.0)),
    Param("measurement_topic", protocol.LEVELS, "the levels it diagnoses from: the "
          f"sensors' {protocol.LEVELS}, or the estimator node's {protocol.ESTIMATED_LEVELS}",
          choices=(protocol.LEVELS, protocol.ESTIMATED_LEVELS)),
)


@dataclass(frozen=True)
class DiagnoserConfig:
    dt: float = 1.0
    threshold: float = 12.0
    sensor_noise_sigma: float = 0.0
    model_error_std: float = 0.05

    @classmethod
    def from_values(cls, values: dict, dt: float) -> DiagnoserConfig:
        return cls(dt=dt, threshold=values["threshold"],
                   sensor_noise_sigma=values["sensor_noise_sigma"],
                   model_error_std=values["model_error_std"])


@dataclass
class Diagnosis:
    """What the diagnoser says after a measurement: the scenario (each fault from the step
    it applies from), the step it decided at, its confidence in the scenario and its
    candidates with their probabilities (best first), and what the decision cost."""

    scenario: faults.Scenario
    decided_step: int
    confidence: float
    candidates: list[tuple[str, float]]
    """(scenario with every fault present, probability), best first."""
    changed: bool
    decision_ms: float = 0.0
    model_evaluations: int = 0


def found_fields(told: Diagnosis) -> dict:
    """What a diagnosis adds to the announcement's key-values (``protocol.diagnosis_status``):
    the step it was decided at, its confidence, its candidates as ``scenario:probability``
    joined by ``; `` (best first), and what the decision cost."""
    return {"decided_step": told.decided_step, "confidence": f"{told.confidence:.6g}",
            "candidates": "; ".join(f"{name}:{p:.4g}" for name, p in told.candidates),
            "decision_ms": f"{told.decision_ms:.4f}",
            "model_evaluations": told.model_evaluations}


@functools.lru_cache(maxsize=1024)
def single_faults(base: tuple[faults.Fault, ...]) -> tuple[faults.Fault, ...]:
    """Every fault the bank tries beside ``base``: each kind on each component whose part
    ``base`` leaves free, the leak constant and flow coefficient on their grids."""
    struck = {f.struck for f in base}
    found = []
    for kind in faults.KINDS:
        magnitudes = {"leak": LEAK_CONSTANTS, "valve_degraded": FLOW_COEFFICIENTS}.get(
            kind.name, (kind.default,))
        for component in kind.components:
            if (component, kind.part) not in struck:
                found += [faults.Fault(kind.name, component, m) for m in magnitudes]
    return tuple(found)


@functools.lru_cache(maxsize=4096)
def _hypotheses(base: tuple[faults.Fault, ...], last: tuple[faults.Fault, ...],
                runners_up: tuple[faults.Fault, ...]):
    """(each hypothesis's faults, their effects (H, 5, 6), their sensor modes (H, 6)) for a
    base (its faults with onset 0), the faults it announced last and their runners-up:
    the base with one more fault, the base with its last faults replaced by one other, or
    by a runner-up and one more. The same for every trial that reaches that base, so
    built once."""
    kept = tuple(f for f in base if f not in last)
    found, seen = [base], {frozenset(base)}

    def add(hypothesis):
        if len(hypothesis) <= MAX_FAULTS and frozenset(hypothesis) not in seen:
            seen.add(frozenset(hypothesis))
            found.append(hypothesis)
    for fault in single_faults(base):
        add(base + (fault,))
    if last:
        for fault in single_faults(kept):
            add(kept + (fault,))
        for first in runners_up:
            for fault in single_faults(kept + (first,)):
                add(kept + (first, fault))
    effects = np.repeat(faults.NOMINAL_EFFECTS[None], len(found), axis=0)
    sense = np.zeros((len(found), model.N_TANKS), dtype=np.int64)
    for h, hypothesis in enumerate(found):
        for fault in hypothesis:
            if fault.sensor:
                sense[h, fault.index] = BIASED if fault.kind == "sensor_bias" else STUCK
            else:
                faults.apply_effect(effects[h], fault)
    for array in (effects, sense):
        array.flags.writeable = False
    return found, effects, sense


@njit(cache=True)
def _observe_bank(levels, variance, effects, sense, bias, samples, bias_weight, held, cusum,
                  started, z, valves, step, dt, q, sigma, floor, totals) -> int:
    """One measurement through the whole bank, in place: each filter's prediction (the
    plant's kernel under its hypothesis), the likelihood of ``z``, its correction, the
    CUSUM against the base (row 0), and the restart of every hypothesis that did no better
    than the base. Returns the model evaluations."""
    n, tanks = levels.shape
    predicted = np.empty(tanks)
    base = np.empty(tanks)  # the base's (row 0's) log-likelihood of each reading
    evaluations = 0
    fresh = np.zeros(n, dtype=np.bool_)
    # How an error in one tank's estimate reaches every tank in a step (the conduit mixes
    # the open tanks, a side short of fuel draws from the other): the base's Jacobian, by
    # finite differences of the kernel, stands for every hypothesis's.
    squared = np.zeros((tanks, tanks))
    if step > 0:
        at, moved = levels[0].copy(), np.empty(tanks)
        model.state_step(at, valves, effects[0], dt, predicted)
        for j in range(tanks):
            at[j] += _JACOBIAN_STEP
            model.state_step(at, valves, effects[0], dt, moved)
            at[j] -= _JACOBIAN_STEP
            for i in range(tanks):
                squared[i, j] = ((moved[i] - predicted[i]) / _JACOBIAN_STEP) ** 2
        evaluations += tanks + 1
    for h in range(n):
        if step > 0:
            model.state_step(levels[h], valves, effects[h], dt, predicted)
            evaluations += 1
        else:  # the full tanks of every trial: the prior is exact
            predicted[:] = levels[h]
        total = 0.0
        for i in range(tanks):
            p = predicted[i]
            if step > 0:
                spread_in = q
                for j in range(tanks):
                    spread_in += squared[i, j] * variance[h, j]
            else:
                spread_in = variance[h, i]
            # a level the model clips to 0 (an empty tank) is no surer than the model: an
            # empty tank reads exactly 0, and a hypothesis that happens to clip there must
            # not win over one that predicts a trace
            v = spread_in if p > 0.0 else q
            noise = (sigma * max(p, 0.0)) ** 2
            mode = sense[h, i]
            residual = z[i] - p
            first = (mode == STUCK and math.isnan(held[h, i])) or \
                (mode == BIASED and samples[h, i] == 0)
            if mode == STUCK and first:
                held[h, i] = z[i]
            b = residual if mode == BIASED and first else bias[h, i]  # a first reading sets it
            fresh[h] = fresh[h] or first
            if mode == BIASED:
                expected = max(p + b, 0.0)
            elif mode == STUCK:
                expected = held[h, i]
            else:
                expected = p
            # a stuck sensor repeats its reading exactly (a bias cut to 0 reads 0), but the
            # level it is held against is no surer than the model: a tank whose level does
            # not move reads the same either way, and must not look stuck
            exact = mode == STUCK or (mode == BIASED and p + b <= 0.0)
            spread = (q if exact else v + noise) + floor
            if mode == BIASED and samples[h, i] > 0:  # the estimate's own uncertainty
                spread += 1.0 / bias_weight[h, i]
            innovation = z[i] - expected
            loglik = -0.5 * (innovation * innovation / spread + math.log(2 * math.pi * spread))
            if h == 0:
                base[i] = loglik
            # a reading that set its sensor fault's magnitude tells nothing of that fault yet
            total += base[i] if first else loglik
            used = mode != STUCK and not (mode == BIASED and z[i] <= 0.0)
            gain = v / (v + noise + floor) if used else 0.0
            corrected = z[i] - b if mode == BIASED else z[i]
            levels[h, i] = max(p + gain * (corrected - p), 0.0)
            variance[h, i] = (1.0 - gain) * v
            if mode == BIASED and used:
                # the mean of its residuals, each weighed by the inverse of its variance: an
                # empty tank's biased sensor reads b exactly, and its readings then settle
                # the estimate that noisy ones at fuller levels only approached
                weight = 1.0 / (v + noise + floor)
                samples[h, i] += 1
                bias_weight[h, i] += weight
                bias[h, i] += weight * (residual - bias[h, i]) / bias_weight[h, i]
        totals[h] = total
    for h in range(1, n):
        cusum[h] = max(0.0, cusum[h] + totals[h] - totals[0])
        if cusum[h] <= 0.0 and not fresh[h]:
            # Page's test at 0: the hypothesis starts again from the base, its fault (if it
            # comes) later; a sensor fault of its own is estimated anew
            levels[h] = levels[0]
            variance[h] = variance[0]
            for i in range(tanks):
                if sense[h, i] != sense[0, i]:
                    held[h, i] = np.nan
                    bias[h, i] = bias_weight[h, i] = 0.0
                    samples[h, i] = 0
            started[h] = step + 1
    return evaluations


class Diagnoser:
    """One trial's diagnosis: ``reset`` at its start, then ``observe`` each measurement in
    step order with the valves the plant stepped with to reach it."""

    def __init__(self, config: DiagnoserConfig = DiagnoserConfig()):
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.base = faults.NO_FAULT
        self.last: tuple[faults.Fault, ...] = ()  # announced last (can be revised)
        self.runners_up: tuple[faults.Fault, ...] = ()
        self.step_index: int | None = None
        self._build(model.initial_levels(), np.zeros(model.N_TANKS), {})
        self.told = Diagnosis(faults.NO_FAULT, -1, 1.0, [(faults.NONE_TEXT, 1.0)], False)

    def _build(self, levels, variance, sensors: dict[int, tuple]) -> None:
        """The bank beside ``self.base``, every filter starting from the base's estimate;
        the base's sensor faults keep their bias (with its samples) or held reading."""
        present = _present(self.base).faults
        last = tuple(replace(f, onset_step=0) for f in self.last)
        self.hypotheses, self.effects, self.sense = _hypotheses(present, last, self.runners_up)
        n = len(self.hypotheses)
        self.levels = np.repeat(np.asarray(levels, float)[None], n, axis=0)
        self.variance = np.repeat(np.asarray(variance, float)[None], n, axis=0)
        self.bias, self.samples = np.zeros((n, 6)), np.zeros((n, 6), dtype=np.int64)
        self.bias_weight = np.zeros((n, 6))  # the summed inverse variances of its residuals
        self.held = np.full((n, 6), np.nan)
        for fault in self.base.sensing():
            i, kept = fault.index, self.sense[:, fault.index] == self.sense[0, fault.index]
            if fault.kind == "sensor_bias":
                self.bias[kept, i], self.samples[kept, i], self.bias_weight[kept, i] = \
                    sensors[i]
            else:
                self.held[kept, i] = sensors[i][0]
        self.cusum, self.started = np.zeros(n), np.zeros(n, dtype=np.int64)
        self.totals = np.zeros(n)
        self._names: dict[int, str] = {}

    def name(self, h: int) -> str:
        """Hypothesis ``h`` as a canonical scenario, every fault present."""
        if h not in self._names:
            self._names[h] = str(faults.Scenario(self.hypotheses[h]))
        return self._names[h]

    def observe(self, measured, valves, step_index: int) -> Diagnosis:
        """The diagnosis after the measurement of ``step_index`` (``valves``: the
        configuration the plant stepped with to reach it; ignored at step 0)."""
        started = time.perf_counter()
        if step_index != (0 if self.step_index is None else self.step_index + 1):
            raise ValueError(f"step {step_index} does not follow step {self.step_index}")
        cfg = self.config
        evaluations = _observe_bank(
            self.levels, self.variance, self.effects, self.sense, self.bias, self.samples,
            self.bias_weight, self.held, self.cusum, self.started, np.asarray(measured, dtype=float),
            np.asarray(valves, dtype=float), step_index, cfg.dt, cfg.model_error_std ** 2,
            cfg.sensor_noise_sigma, VARIANCE_FLOOR, self.totals)
        self.step_index = step_index
        changed = self._decide(step_index)
        prior = np.full(len(self.cusum), 1.0 / max(len(self.cusum) - 1, 1))
        prior[0] = 1.0
        weights = prior * np.exp(self.cusum - self.cusum.max())
        weights /= weights.sum()
        order = np.argsort(-weights, kind="stable")[:CANDIDATES]
        self.told = Diagnosis(self.base, step_index, float(weights[0]),
                              [(self.name(h), float(weights[h])) for h in order], changed,
                              (time.perf_counter() - started) * 1e3, evaluations)
        return self.told

    def _decide(self, step: int) -> bool:
        """Announce (or revise with) the best hypothesis once its CUSUM passes the
        threshold; the bank is then built anew around the new base."""
        best = int(np.argmax(self.cusum))
        if best == 0 or self.cusum[best] < self.config.threshold:
            return False
        chosen = self.hypotheses[best]
        present = self.hypotheses[0]
        if any(f.kind == "sensor_bias" and f not in present
               and self.samples[best, f.index] == 0 for f in chosen):
            return False  # a bias with no reading to estimate it from yet (its were cut)
        first = int(self.started[best])
        new = []
        for fault in (f for f in chosen if f not in present):
            if fault.kind == "sensor_bias":  # as a bias may be written
                b = float(np.clip(self.bias[best, fault.index], -100.0, 100.0))
                fault = replace(fault, magnitude=b if b else 1e-9)
            # the onset is the change time Page's test found: the first measurement the
            # hypothesis explains, or the step into it for a fault of the dynamics
            new.append(replace(fault, onset_step=first if fault.sensor else max(first - 1, 0)))
        # the runners-up: the best other hypotheses' own faults (a pair may replace these)
        order = np.argsort(-self.cusum, kind="stable")
        self.runners_up = tuple(dict.fromkeys(
            f for h in order[1:1 + 4 * RUNNERS_UP] if h not in (0, best)
            for f in self.hypotheses[h] if f not in present))[:RUNNERS_UP]
        kept = [f for f in self.base.faults if replace(f, onset_step=0) in chosen]
        self.base, self.last = faults.Scenario(tuple(kept) + tuple(new)), tuple(new)
        sensors = {f.index: (float(self.bias[best, f.index]), int(self.samples[best, f.index]),
                             float(self.bias_weight[best, f.index]))
                   if f.kind == "sensor_bias" else (float(self.held[best, f.index]),)
                   for f in self.base.sensing()}
        self._build(self.levels[best], self.variance[best], sensors)
        return True


def _present(scenario: faults.Scenario) -> faults.Scenario:
    """Every fault of ``scenario`` present now (onset 0)."""
    return scenario.known_at(faults.MAX_ONSET)
