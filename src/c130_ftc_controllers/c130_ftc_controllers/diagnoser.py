"""A model-based fault diagnoser: finds the fault scenario in the measurements, late and
sometimes wrong, instead of being told it (the fault injector's oracle).

It knows what the estimator knows (the nominal model in the plant's substeps, the valves
the plant applied in each, the sensor noise, the full tanks at the start) and nothing of
the fault. Its method is a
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
  likely onset. When the best one passes ``threshold`` (nats), and each fault it adds
  passes it on its own (over the same hypothesis without that fault: a second fault that
  only fits the noise is not named), its fault is announced (or the last announced fault
  is revised) and becomes part of the base; the bank is built anew for what may come
  next. That is how double faults are found: one, then the other.
- A revision the old bank held goes on in the new one with its own filter and its
  evidence against the announcement (Wald's test from where it stood, both ways at the
  threshold; rejected, it is a Page test again): built afresh from the announced
  hypothesis's filter, it would have lost what told it apart (a leak announced for a
  biased sensor's first reading, whose filter took the jump for a level, left a bias
  estimated near 0).
- A fault that grows (``growing_faults``) is tried at each of a grid of growth rates, its
  magnitude linear in the time since the onset its test finds; it is announced growing
  at its rate to the worst the bank tries (only its rate shows while it grows), and
  revised as any announcement: to another rate, or to the abrupt fault of its size once
  it stops (docs/diagnoser.md, "Faults that grow").
- A bias is filtered with the level, a constant whose prior is a normal about 0
  (``BIAS_PRIOR_STD``): the reading at its onset is scored by how likely some bias made
  it (scored as the base's, a leak that half explains the jump won), and it is announced
  once a second reading confirms it (the first reading after any change fits a bias of
  its own size). A stuck sensor's first reading is a working sensor's, scored under the
  hypothesis's own model, and it holds it after; a stuck sensor in a bank built anew holds
  what the likeliest of the old bank's held (scored as the base's, its first reading gave
  a revision the announcement's fit for nothing: a leak's tank "stuck" took the leak's
  place), and its onset is the first of the readings it has repeated.

The one threshold trades detection delay against false alarms (the report's figure). A
diagnosis decided from the measurement of step k is acted on from step k + 1; each fault
in it carries the onset the test estimated, a time (model.md "Onsets are times"): for a
sensor fault the time of the first measurement it explains, for a fault of the dynamics
the start of the control period into it; so an estimator told of it late can filter the
trial again as if it had known. The model error is a variance per unit time (a period of
``T`` adds ``T`` times it), so the evidence a fault gives per unit time, and the delay
in time to detect it, do not depend on the control period where the model error is what
limits them.

Why not filterpy's ``MMAEFilterBank`` / ``IMMEstimator``: they run their filters one after
another in Python (here a bank of 85 to 400 hypotheses, at 30-50 us a filter a step,
against a closed loop of about 1 ms a step on two cores), and they know neither this
plant's model nor its multiplicative, state-dependent sensor noise. Here the bank is one
compiled pass, a few tenths of a millisecond.
"""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field, replace

import numpy as np

from c130_fuel_sim import faults, model, protocol
from c130_fuel_sim.parameters import Param

from .diagnoser_bank import BIASED, STUCK, observe_bank
from .trial_steps import substep_valves

#: Magnitudes the bank tries for the kinds that have one (a bias is estimated instead).
LEAK_CONSTANTS = (2.0, 4.0, 8.0, 16.0, 32.0)
FLOW_COEFFICIENTS = (0.1, 0.25, 0.5, 0.75)
#: Growth rates the bank tries for the faults that grow (``faults.growth_rate``: per unit
#: time, a leak's drain 1/F, a pump's lost capacity 1 - c, a valve's lost flow coefficient
#: 1 - k), a factor 2 apart: from a fault grown in 2.5 time units (the paper's leak, a
#: pump failure) to one of 40 (a leak of F=16, a pump to c=0.5).
GROWTH_RATES = {"leak": (0.05, 0.025, 0.0125, 0.00625, 0.003125),
                "pump_degraded": (0.4, 0.2, 0.1, 0.05, 0.025, 0.0125),
                "valve_degraded": (0.4, 0.2, 0.1, 0.05, 0.025, 0.0125)}
#: What a growing fault is written to grow to. While it grows, only its rate shows (its
#: full size and duration are told apart once it stops), so it is written as growing at
#: its rate to the worst the bank tries (a leak of F=2, a failed pump, a valve of k=0.1),
#: and a revision stops it (an abrupt fault of its size) when it stops.
GROWN_TO = {"leak": LEAK_CONSTANTS[0], "pump_degraded": 0.0,
            "valve_degraded": FLOW_COEFFICIENTS[0]}
#: What a bias is before its first reading (level units): a normal about 0 with this
#: standard deviation, as likely either way and up to a full tank's 100 within two of it.
BIAS_PRIOR_STD = 50.0
#: The readings a new bias must have explained before it is announced: the first reading
#: after any change fits a bias of its own size, the second shows whether it holds.
BIAS_READINGS = 2
#: A measurement's variance never goes below this (level units squared): exact data (no
#: noise) still has the last bits of floating point.
VARIANCE_FLOOR = 1e-8
#: How many candidates a diagnosis lists (the DX competitions' output), best first: their
#: probabilities are the bank's posterior weights, the prior (half on the base, half
#: shared by the alternatives) times exp(CUSUM) against the base's exp(0), normalised.
CANDIDATES = 5
#: The most faults a diagnosis names: the single and double faults of the FDI literature
#: (and a bound on what a wrong first diagnosis can drag in after it).
MAX_FAULTS = 2
#: How many runners-up of an announcement are kept as the first of a pair that may replace
#: it: two faults at once can look, at first, like a third single one (a leak beside a
#: stuck sensor on the same side looks like a failed pump), and only a pair explains what
#: follows.
RUNNERS_UP = 3

#: The diagnoser node's parameters (ROS-free, as every table). It has no ``dt``: it takes
#: the plant's substep from each trial's start event, and each measurement's time from
#: the substeps it is handed the valves of.
DIAGNOSER = (
    Param("threshold", 12.0, "nats of log-likelihood ratio a fault's CUSUM must pass before "
          "it is announced: higher is later and with fewer false alarms", bounds=(0.1, 1e4)),
    Param("sensor_noise_sigma", 0.0, "sigma of the multiplicative sensor gain N(1, sigma) "
          "the diagnoser assumes (a campaign sets the condition's)", bounds=(0.0, 1.0)),
    Param("model_error_std", 0.05, "absolute standard deviation over one time unit of what "
          "the model does not know, in level units; a control period of T adds T times its "
          "variance", bounds=(1e-4, 100.0)),
    Param("growing_faults", True, "whether the bank tries faults that grow (a ramp at each "
          "of GROWTH_RATES, from its own onset) beside the abrupt ones"),
    Param("measurement_topic", protocol.LEVELS, "the levels it diagnoses from: the "
          f"sensors' {protocol.LEVELS}, or the estimator node's {protocol.ESTIMATED_LEVELS}",
          choices=(protocol.LEVELS, protocol.ESTIMATED_LEVELS)),
)


@dataclass(frozen=True)
class DiagnoserConfig:
    dt: float = 1.0
    """The plant's substep (``plant_dt``)."""
    threshold: float = 12.0
    sensor_noise_sigma: float = 0.0
    model_error_std: float = 0.05
    growing_faults: bool = True

    @classmethod
    def from_values(cls, values: dict, dt: float) -> DiagnoserConfig:
        return cls(dt=dt, threshold=values["threshold"],
                   sensor_noise_sigma=values["sensor_noise_sigma"],
                   model_error_std=values["model_error_std"],
                   growing_faults=values["growing_faults"])


@dataclass
class Diagnosis:
    """What the diagnoser says after a measurement: the scenario (each fault from the time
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


#: Kinds the bank does not try abrupt: a pump degraded at once (a pump that degrades is
#: tried as it grows, ``GROWTH_RATES``).
UNTRIED_KINDS = ("pump_degraded",)


def growing(kind: str, component: str, rate: float) -> faults.Fault:
    """The fault of ``kind`` on ``component`` growing at ``rate`` (``faults.growth_rate``)
    to ``GROWN_TO``."""
    full = GROWN_TO[kind]
    change = 1.0 / full if kind == "leak" else 1.0 - full
    return faults.Fault(kind, component, full, ramp=change / rate)


@functools.lru_cache(maxsize=1024)
def single_faults(base: tuple[faults.Fault, ...],
                  grows: bool = False) -> tuple[faults.Fault, ...]:
    """Every fault the bank tries beside ``base``: each kind (but ``UNTRIED_KINDS``) on
    each component whose part ``base`` leaves free, the leak constant and flow
    coefficient on their grids; where it ``grows``, then each kind that grows at each of
    its ``GROWTH_RATES``."""
    struck = {f.struck for f in base}
    found = []
    for kind in (k for k in faults.KINDS if k.name not in UNTRIED_KINDS):
        magnitudes = {"leak": LEAK_CONSTANTS, "valve_degraded": FLOW_COEFFICIENTS}.get(
            kind.name, (kind.default,))
        for component in kind.components:
            if (component, kind.part) not in struck:
                found += [faults.Fault(kind.name, component, m) for m in magnitudes]
    for name, rates in GROWTH_RATES.items() if grows else ():
        kind = faults.KIND_BY_NAME[name]
        for component in kind.components:
            if (component, kind.part) not in struck:
                found += [growing(name, component, r) for r in rates]
    return tuple(found)


@dataclass(frozen=True, eq=False)
class _Bank:
    """A bank's hypotheses, as built for a base (the same for every trial that reaches
    it, so built once)."""

    hypotheses: list[tuple[faults.Fault, ...]]
    effects: np.ndarray
    """(H, 5, 6): each hypothesis's effects on the model, of its abrupt faults."""
    slopes: np.ndarray
    """(H, R, 5, 6): how each of its (up to R) growing faults changes them per unit time
    while it grows (R = 0 in a bank of abrupt faults)."""
    spans: np.ndarray
    """(H, R): how long each grows (its ramp)."""
    owners: np.ndarray
    """(H, R): whose onset each growing fault has: the base's fault of that index (its
    announced onset), or -1, the hypothesis's own (the onset its test found)."""
    sense: np.ndarray
    """(H, 6): each hypothesis's sensor modes."""
    keys: list[frozenset]
    """Each hypothesis by ``_key``, and ``rows`` the row of each key."""
    rows: dict[frozenset, int]
    without: list[tuple[frozenset, ...]]
    """Each hypothesis's key without each of its faults, in its order."""
    fewer: np.ndarray
    """(H, MAX_FAULTS + 1): each hypothesis's row without one of the faults it adds to
    the base (where the bank holds it), padded with the base's row 0."""
    names: dict[int, str] = field(default_factory=dict)
    """Each hypothesis as a canonical scenario, once asked for."""


@functools.lru_cache(maxsize=4096)
def _hypotheses(base: tuple[faults.Fault, ...], last: tuple[faults.Fault, ...],
                runners_up: tuple[faults.Fault, ...], grows: bool = False) -> _Bank:
    """The bank for a base (its faults with onset 0), the faults it announced last and
    their runners-up: the base with one more fault, the base with its last faults replaced
    by one other, or by a runner-up and one more (faults that grow among them where it
    ``grows``)."""
    kept = tuple(f for f in base if f not in last)
    found, rows = [base], {_key(base): 0}

    def add(hypothesis):
        key = _key(hypothesis)
        if len(hypothesis) <= MAX_FAULTS and key not in rows:
            rows[key] = len(found)
            found.append(hypothesis)
    for fault in single_faults(base, grows):
        add(base + (fault,))
    if last:
        for fault in single_faults(kept, grows):
            add(kept + (fault,))
        for first in runners_up:
            for fault in single_faults(kept + (first,), grows):
                add(kept + (first, fault))
    keys = list(rows)
    without = [tuple(key - {_named(f)} for f in hypothesis)
               for key, hypothesis in zip(keys, found)]
    effects = np.repeat(faults.NOMINAL_EFFECTS[None], len(found), axis=0)
    sense = np.zeros((len(found), model.N_TANKS), dtype=np.int64)
    fewer = np.zeros((len(found), MAX_FAULTS + 1), dtype=np.int64)
    ramps = max((sum(bool(f.ramp) for f in hypothesis) for hypothesis in found), default=0)
    slopes = np.zeros((len(found), ramps, *effects.shape[1:]))
    spans, owners = np.zeros((len(found), ramps)), np.full((len(found), ramps), -1)
    for h, hypothesis in enumerate(found):
        r = 0
        for fault in hypothesis:
            if fault.sensor:
                sense[h, fault.index] = BIASED if fault.kind == "sensor_bias" else STUCK
            elif fault.ramp:
                grown = faults.NOMINAL_EFFECTS.copy()
                faults.apply_effect(grown, fault)
                slopes[h, r] = (grown - faults.NOMINAL_EFFECTS) / fault.ramp
                spans[h, r] = fault.ramp
                owners[h, r] = base.index(fault) if fault in base else -1
                r += 1
            else:
                faults.apply_effect(effects[h], fault)
        added = [j for j, f in enumerate(hypothesis) if f not in base]
        for column, j in enumerate(added if h else (), 1):
            fewer[h, column] = rows.get(without[h][j], 0)
    for array in (effects, slopes, spans, owners, sense, fewer):
        array.flags.writeable = False
    return _Bank(found, effects, slopes, spans, owners, sense, keys, rows, without, fewer)


def _named(fault: faults.Fault) -> faults.Fault | tuple[str, str]:
    """A fault as a bank tells it apart: a bias by its sensor alone (its size is
    estimated, not tried)."""
    return (fault.kind, fault.component) if fault.kind == "sensor_bias" else fault


def _key(hypothesis: tuple[faults.Fault, ...]) -> frozenset:
    """A hypothesis as a set of faults as a bank tells them apart: how a bank finds its
    hypotheses in the bank before it."""
    return frozenset(_named(f) for f in hypothesis)


@functools.lru_cache(maxsize=4096)
def _continued(old: _Bank, new: _Bank, best: int) -> np.ndarray:
    """(H, MAX_FAULTS + 1) for the hypotheses of ``new``, built after ``old``'s row
    ``best`` was announced: the rows of ``old`` that each revision (a hypothesis without
    all of ``best``'s faults) may go on from, -1 where none: itself (first), or itself
    with one fault fewer; -1 throughout for the rest, which start from ``best``."""
    announced = old.keys[best]
    found = np.full((len(new.hypotheses), MAX_FAULTS + 1), -1, dtype=np.int64)
    for h, key in enumerate(new.keys):
        if announced <= key:
            continue
        for j, parent in enumerate((key, *new.without[h])):
            found[h, j] = old.rows.get(parent, -1)
    found.flags.writeable = False
    return found


class Diagnoser:
    """One trial's diagnosis: ``reset`` at its start, then ``observe`` each measurement in
    step order with the valves the plant applied in each substep since the one before."""

    bank: _Bank
    # each hypothesis's filter (H, 6): its levels and their variances, its biases, their
    # variances and their covariances with the levels, the readings each bias took in,
    # the readings held (nan: none yet); and its test: its CUSUM (or Wald's statistic,
    # where ``tested``) against the base and the step it started at
    levels: np.ndarray
    variance: np.ndarray
    bias: np.ndarray
    bias_var: np.ndarray
    cross: np.ndarray
    samples: np.ndarray
    held: np.ndarray
    cusum: np.ndarray
    tested: np.ndarray
    started: np.ndarray

    def __init__(self, config: DiagnoserConfig = DiagnoserConfig()):
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.base = faults.NO_FAULT
        self.last: tuple[faults.Fault, ...] = ()  # announced last (can be revised)
        self.runners_up: tuple[faults.Fault, ...] = ()
        self.step_index: int | None = None
        self.substep = 0  # the plant's substeps up to the last measurement
        self.times: list[float] = []  # the time of each measurement
        self.reading = np.full(model.N_TANKS, np.nan)  # the last measurement
        self.read_since = np.zeros(model.N_TANKS, dtype=np.int64)  # unchanged since
        self._build()
        self.told = Diagnosis(faults.NO_FAULT, -1, 1.0, [(faults.NONE_TEXT, 1.0)], False)

    def _build(self, best: int | None = None, step: int = -1) -> None:
        """The bank beside ``self.base``: at a trial's start, every filter on the full
        tanks; after the old bank's row ``best`` was announced at ``step``, each revision
        of it (a hypothesis without all of its faults) that the old bank held, itself or
        with one fault fewer, goes on from there, tested against the announcement with the
        evidence it had (a leak announced for a bias's first reading, which it half
        explains, gives way to the bias, which explains what follows); every other
        hypothesis starts from ``best``'s estimate. A sensor mode that the hypothesis it
        goes on from did not have is estimated anew."""
        old = None if best is None else (self.bank, self.cusum, self.started, (
            self.levels, self.variance, self.bias, self.bias_var, self.cross, self.samples,
            self.held))
        self.bank = _hypotheses(_present(self.base).faults,
                                tuple(replace(f, onset=0) for f in self.last),
                                self.runners_up, self.config.growing_faults)
        self.hypotheses, self.sense = self.bank.hypotheses, self.bank.sense
        n = len(self.hypotheses)
        self.totals = np.zeros(n)
        if old is None:
            self.levels = np.repeat(model.initial_levels()[None], n, axis=0)
            self.variance = np.zeros((n, model.N_TANKS))
            self.bias, self.cross = np.zeros((n, model.N_TANKS)), np.zeros((n, model.N_TANKS))
            self.bias_var = np.full((n, model.N_TANKS), BIAS_PRIOR_STD ** 2)
            self.samples = np.zeros((n, model.N_TANKS), dtype=np.int64)
            self.held = np.full((n, model.N_TANKS), np.nan)
            self.cusum = np.zeros(n)
            self.started = np.zeros(n, dtype=np.int64)
            self.tested = np.zeros(n, dtype=np.bool_)
            return
        bank, cusum, started, states = old
        candidates = _continued(bank, self.bank, best)
        # a revision goes on as itself, or else from the better of itself with one fault fewer
        scores = np.where(candidates >= 0, cusum[candidates], -np.inf)
        scores[:, 0] = np.where(candidates[:, 0] >= 0, np.inf, -np.inf)
        parent = candidates[np.arange(n), np.argmax(scores, axis=1)]
        behind = np.where(parent >= 0, cusum[parent] - cusum[best], -np.inf)
        self.tested = behind > -self.config.threshold
        parent = np.where(self.tested, parent, best)
        self.cusum = np.where(self.tested, behind, 0.0)
        self.started = np.where(self.tested, started[parent], step + 1)
        (self.levels, self.variance, self.bias, self.bias_var, self.cross, self.samples,
         self.held) = (state[parent] for state in states)
        anew = self.sense != bank.sense[parent]
        self.bias[anew], self.bias_var[anew], self.cross[anew] = 0.0, BIAS_PRIOR_STD ** 2, 0.0
        self.samples[anew], self.held[anew] = 0, np.nan
        # a stuck sensor holds what it read when it stuck, whatever else a hypothesis says:
        # a new one holds what the likeliest of the old bank's stuck ones held (from its
        # first reading, it would have the announcement's fit of it for nothing)
        held = states[-1]
        for i in range(model.N_TANKS):
            holding = (bank.sense[:, i] == STUCK) & ~np.isnan(held[:, i])
            if holding.any():
                likeliest = np.flatnonzero(holding)[np.argmax(cusum[holding])]
                self.held[anew[:, i] & (self.sense[:, i] == STUCK), i] = held[likeliest, i]

    def name(self, h: int) -> str:
        """Hypothesis ``h`` as a canonical scenario, every fault present."""
        names = self.bank.names
        if h not in names:
            names[h] = str(faults.Scenario(self.hypotheses[h]))
        return names[h]

    def observe(self, measured, valves, step_index: int) -> Diagnosis:
        """The diagnosis after the measurement of ``step_index`` (``valves``: those the
        plant applied in each substep since the measurement before,
        ``trial_steps.substep_valves``; ignored at step 0)."""
        started = time.perf_counter()
        if step_index != (0 if self.step_index is None else self.step_index + 1):
            raise ValueError(f"step {step_index} does not follow step {self.step_index}")
        cfg = self.config
        measured = np.asarray(measured, dtype=float)
        valves = substep_valves(valves)
        # the model error over the period predicted (at step 0 none is, and the error of
        # a reading a hypothesis makes certain is one time unit's)
        span = len(valves) * cfg.dt if step_index else 1.0
        # a growing fault grows from its onset: the base's from the one announced, a
        # hypothesis's own from where its test last started it (``_ramp_onset``)
        bank = self.bank
        own = self._ramp_onset(self.started)
        onsets = np.array([f.onset for f in self.base.faults] or [0.0])
        origins = np.where(bank.owners < 0, own[:, None], onsets[np.maximum(bank.owners, 0)])
        evaluations = observe_bank(
            self.levels, self.variance, bank.effects, bank.slopes, origins, bank.spans,
            self.substep * cfg.dt, self.sense, self.bias, self.bias_var,
            self.cross, self.samples, self.held, self.cusum, self.tested, self.started,
            measured, valves, step_index, cfg.dt, cfg.model_error_std ** 2 * span,
            cfg.sensor_noise_sigma, VARIANCE_FLOOR, cfg.threshold, BIAS_PRIOR_STD ** 2,
            self.totals)
        self.step_index = step_index
        if step_index:
            self.substep += len(valves)
        self.times.append(self.substep * cfg.dt)
        self.read_since[measured != self.reading] = step_index
        self.reading = measured.copy()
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

    def _ramp_onset(self, started):
        """The onset of a growing fault whose test started at measurement ``started``
        (an array): a substep before the period into it, so that it has grown a substep's
        worth in the first substep it explains (from the period's start, it would explain
        nothing there, and the test that restarts at every measurement it loses would never
        see it); from the trial's start, 0."""
        times = np.asarray(self.times if self.times else [0.0])
        return np.maximum(times[np.maximum(started - 1, 0)] - self.config.dt, 0.0)

    def _decide(self, step: int) -> bool:
        """Announce (or revise with) the best hypothesis whose test passes the threshold,
        each fault it adds by the threshold on its own (over the same hypothesis without
        it: a second fault that only fits the noise is not named); the bank is then built
        anew around the new base."""
        margin = self.cusum - self.cusum[self.bank.fewer].max(axis=1)
        passed = np.where(margin >= self.config.threshold, self.cusum, -np.inf)
        passed[0] = -np.inf
        best = int(np.argmax(passed))
        if not np.isfinite(passed[best]):
            return False
        chosen = self.hypotheses[best]
        present = self.hypotheses[0]
        if any(f.kind == "sensor_bias" and f not in present
               and self.samples[best, f.index] < BIAS_READINGS for f in chosen):
            return False  # a bias not yet confirmed by a reading after the one it explains
        first = int(self.started[best])
        new = []
        for fault in (f for f in chosen if f not in present):
            if fault.kind == "sensor_bias":  # as a bias may be written
                b = float(np.clip(self.bias[best, fault.index], -100.0, 100.0))
                fault = replace(fault, magnitude=b if b else 1e-9)
            # the onset is the change time the test found: the first measurement the
            # hypothesis explains, or the start of the period into it for a fault of the
            # dynamics; a stuck sensor has repeated its reading (noise and all) since it
            # stuck, which may be before the bank it was found in began
            onset = first if fault.sensor else max(first - 1, 0)
            if fault.kind == "sensor_stuck":
                onset = min(onset, int(self.read_since[fault.index]))
            new.append(replace(fault, onset=float(self._ramp_onset(np.array([first]))[0])
                               if fault.ramp else self.times[onset]))
        # the runners-up: the best other hypotheses' own faults (a pair may replace these)
        order = np.argsort(-self.cusum, kind="stable")
        self.runners_up = tuple(dict.fromkeys(
            f for h in order[1:1 + 4 * RUNNERS_UP] if h not in (0, best)
            for f in self.hypotheses[h] if f not in present))[:RUNNERS_UP]
        kept = [f for f in self.base.faults if replace(f, onset=0) in chosen]
        self.base, self.last = faults.Scenario(tuple(kept) + tuple(new)), tuple(new)
        self._build(best, step)
        return True


def _present(scenario: faults.Scenario) -> faults.Scenario:
    """Every fault of ``scenario`` present from 0, a growing one still growing from there
    (its own onset is kept apart, ``_Bank.owners``)."""
    return faults.Scenario(tuple(replace(f, onset=0.0) for f in scenario.faults))
