"""The paper's performance metrics, on the true levels of one trial (model.md)."""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from . import faults, model


def imbalance_series(true_levels: npt.ArrayLike) -> np.ndarray:
    """D_0 ... D_K: the imbalance of every state of the trial, the initial one included."""
    return model.imbalance(np.asarray(true_levels, dtype=float).reshape(-1, model.N_TANKS))


def max_imbalance(series: npt.ArrayLike) -> float:
    return float(np.max(series))


def total_imbalance(series: npt.ArrayLike, spacing: float = 1.0) -> float:
    """Trapezoidal integral of the series with its ``spacing`` (``plant_dt``: the series
    holds every substep's state; one step at the paper's)."""
    series = np.asarray(series, dtype=float)
    return float(np.sum((series[1:] + series[:-1]) / 2.0)) * spacing


def stranded_fuel(true_levels: npt.ArrayLike) -> float:
    """The fuel left in the tanks at the trial's end (its last state): about 0-5 when every
    pump works, what a failed pump kept from the engines otherwise (model.md)."""
    levels = np.asarray(true_levels, dtype=float).reshape(-1, model.N_TANKS)
    return float(model.total_fuel(levels[-1])) if len(levels) else float("nan")


def trial_metrics(true_levels: npt.ArrayLike, plant_dt: float = 1.0) -> dict[str, float]:
    """The metrics in time (model.md): ``true_levels`` holds the state at every substep of
    ``plant_dt`` from time 0 to the end; ``duration`` is the end's time."""
    series = imbalance_series(true_levels)
    return {"steps": len(series) - 1, "max_imbalance": max_imbalance(series),
            "total_imbalance": total_imbalance(series, plant_dt),
            "stranded_fuel": stranded_fuel(true_levels),
            "duration": (len(series) - 1) * plant_dt}


# Student's t, 97.5th percentile, by degrees of freedom (two-sided 95% intervals).
_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
         9: 2.262, 10: 2.228, 11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131,
         16: 2.120, 17: 2.110, 18: 2.101, 19: 2.093, 20: 2.086, 21: 2.080, 22: 2.074,
         23: 2.069, 24: 2.064, 25: 2.060, 26: 2.056, 27: 2.052, 28: 2.048, 29: 2.045,
         30: 2.042, 40: 2.021, 60: 2.000, 120: 1.980}


def t_975(df: int) -> float:
    """The two-sided 95% t quantile; between tabulated degrees of freedom, the next lower
    one (slightly wider, never narrower); 1.96 beyond 120."""
    if df < 1:
        return float("nan")
    if df > 120:
        return 1.96
    return _T975[max(k for k in _T975 if k <= df)]


def mean_ci95(values: npt.ArrayLike) -> tuple[float, float, float]:
    """(mean, low, high): the mean with its 95% t confidence interval."""
    values = np.asarray(values, dtype=float)
    mean = float(values.mean()) if len(values) else float("nan")
    if len(values) < 2:
        return mean, float("nan"), float("nan")
    half = t_975(len(values) - 1) * float(values.std(ddof=1)) / np.sqrt(len(values))
    return mean, mean - half, mean + half


def paired_difference(first: npt.ArrayLike, second: npt.ArrayLike) -> tuple[float, float, float]:
    """(mean, low, high) of ``first - second`` over paired values (the same trials under two
    conditions: the same faults and noise draws), with the 95% t interval of the mean
    difference: the comparison common random numbers allow, far narrower than the two
    means' intervals side by side."""
    first, second = np.asarray(first, dtype=float), np.asarray(second, dtype=float)
    if first.shape != second.shape:
        raise ValueError(f"paired values must match: {first.shape} against {second.shape}")
    return mean_ci95(first - second)


def unpaired_difference(first: npt.ArrayLike, second: npt.ArrayLike) -> tuple[float, float, float]:
    """(mean, low, high) of ``mean(first) - mean(second)`` over different trials, with
    Welch's 95% interval (t at the Welch-Satterthwaite degrees of freedom, rounded down)."""
    first, second = np.asarray(first, dtype=float), np.asarray(second, dtype=float)
    mean = float(first.mean() - second.mean()) if len(first) and len(second) else float("nan")
    if len(first) < 2 or len(second) < 2:
        return mean, float("nan"), float("nan")
    va, vb = first.var(ddof=1) / len(first), second.var(ddof=1) / len(second)
    if va + vb == 0:
        return mean, mean, mean
    df = (va + vb) ** 2 / (va ** 2 / (len(first) - 1) + vb ** 2 / (len(second) - 1))
    half = t_975(int(df)) * float(np.sqrt(va + vb))
    return mean, mean - half, mean + half


def share_ci95(hits: npt.ArrayLike) -> tuple[float, float, float]:
    """(share, low, high): the share of 1s among ``hits`` (each 0 or 1) with Wilson's 95%
    score interval, which stays within [0, 1] and keeps a width at 0% and 100% (Student's
    t has none there: it would say that five trials out of five make a certainty)."""
    hits = np.asarray(hits, dtype=float)
    n = len(hits)
    if not n:
        return float("nan"), float("nan"), float("nan")
    share, z = float(hits.mean()), 1.96
    spread = z * z / n
    centre = (share + spread / 2) / (1 + spread)
    half = z * math.sqrt(share * (1 - share) / n + spread / (4 * n)) / (1 + spread)
    return share, max(0.0, centre - half), min(1.0, centre + half)


#: What ``diagnosis_metrics`` returns, in trials.csv's order.
DIAGNOSIS_METRICS = ("detection_step", "detection_delay_steps", "isolation_delay_steps",
                     "isolated", "false_alarm", "missed", "magnitude_error",
                     "detection_fraction")


def step_of(time: float, period: float = 1.0) -> int:
    """The index of the first measurement taken at or after ``time`` (measurements every
    ``period``): where a diagnosis's steps count a fault from."""
    return max(0, math.ceil(time / period - faults.TIME_TOLERANCE))


def _known_from(decided: int | None, scenario: faults.Scenario, period: float) -> int:
    """The step a diagnosis was given at: a diagnoser's decided step; an oracle's (told
    ahead of the trial) the step its first fault is known from."""
    return decided if decided is not None else step_of(scenario.onset, period)


def fault_mode(fault: faults.Fault) -> tuple[str, str]:
    """(kind, component) of the fault mode ``fault`` is, as an isolation is scored. A
    failed pump is a pump degraded to c = 0 (the same model, bit for bit: model.md), so
    both kinds are one mode, the pump's capacity, as a leak of any F is one: how far its
    c was told right is the magnitude error's to score (a diagnoser that announces a pump
    degrading towards 0 while it grows, ``pump_degraded c=0 ramp=T``, names that mode
    whatever c the pump stops at)."""
    if fault.kind == "pump_failure":
        return "pump_degraded", fault.component
    return fault.kind, fault.component


def diagnosis_metrics(truth: faults.Scenario,
                      diagnoses: Sequence[tuple[int | None, faults.Scenario]], period: float = 1.0,
                      end: float | None = None) -> dict[str, object]:
    """How a trial's diagnosis did against its true scenario, with the diagnostic
    competitions' definitions (DXC'09-'11): ``diagnoses`` are (decided step or None for an
    oracle's, Scenario) in the order they were given; steps are measurements, one every
    ``period``, and a fault's onset counts from the first measurement at or after it.

    - detection_step: the step of the first diagnosis naming a fault ('' if none did);
    - detection_delay_steps: that, after the true onset ('' without a fault or detection);
    - isolation_delay_steps: the last change of the diagnosis, after the onset;
    - isolated: 1 when the last diagnosis names the truth's fault modes (``fault_mode``:
      kinds and components, a failed pump and a degraded one being one mode);
    - false_alarm: 1 when a fault was named in a fault-free trial or before the onset;
    - missed: 1 when a faulty trial's fault was never named;
    - magnitude_error: the mean relative error of the magnitudes of the faults named
      right ('' where none has a magnitude), at the trial's ``end`` (a time): each
      fault's ``faults.effective`` magnitude then, the diagnosed one's against the true
      one's (a fault that grows is told as it has grown, not as it would have; an abrupt
      one's is its magnitude; without ``end``, the full magnitudes);
    - detection_fraction: how far the truth's faults had grown (model.md's phi, of the
      most grown) at the time of the detection step: below 1 for a ramp found while it
      grows, 1 for an abrupt fault, 0 for a false alarm ('' without a fault or detection).
    """
    found = [(_known_from(d, s, period), s) for d, s in diagnoses]
    faulty = [(step, s) for step, s in found if s]
    onset = step_of(truth.onset, period)
    last = found[-1][1] if found else None
    changes = [step for (step, s), (_, before) in zip(found[1:], found) if s != before]
    if found and found[0][1]:
        changes.insert(0, found[0][0])
    detection = faulty[0][0] if faulty else ""
    named = set() if last is None else {fault_mode(f) for f in last.faults}
    errors = []
    if last is not None:
        for fault in last.faults:
            true = next((t for t in truth.faults if fault_mode(t) == fault_mode(fault)), None)
            if true is None or true.magnitude is None:
                continue
            at = math.inf if end is None else end  # inf: the full magnitudes
            size = faults.effective(true, at)
            if size and math.isfinite(size):  # a failed pump's 0 has no relative error
                errors.append(abs(faults.effective(fault, at) - size) / abs(size))
    return {
        "detection_step": detection,
        "detection_delay_steps": faulty[0][0] - onset if truth and faulty else "",
        "isolation_delay_steps": changes[-1] - onset if truth and changes else "",
        "isolated": int(named == {fault_mode(f) for f in truth.faults}),
        "false_alarm": int(bool(faulty) and (not truth or faulty[0][0] < onset)),
        "missed": int(bool(truth) and not faulty),
        "magnitude_error": float(np.mean(errors)) if errors else "",
        "detection_fraction": max(faults.growth(f, faulty[0][0] * period)
                                  for f in truth.faults) if truth and faulty else "",
    }
