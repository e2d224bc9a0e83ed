"""What a prognosis is measured against, with no ROS and no compiled code in it
(``shared/docs/model.md``, "Wear: faults that grow, and what is left"): each fault's
failure threshold and the time it crosses it, and the prognostics literature's metrics of
a trial's series of end-time predictions (Saxena et al., 2008, as NASA's progpy computes
them). The prognoser predicts with the first half, the evaluation scores with both.

Thresholds. A fault's *effective magnitude* is written in the units the model applies it
in (a leak's drain rate ``1/F``, a pump's capacity ``c``, a valve's flow coefficient
``k``, a sensor's bias ``b``); it fails when a leak drains at least ``1/8`` (the paper's
leak), a pump delivers at most half (one engine's demand: ``c <= 0.5``; a failed pump is
``c = 0``), a valve passes at most half (``k <= 0.5``) or a bias reaches 10 in size.
``magnitude`` is the one place that says how a fault's magnitude runs in time; the
crossing is the first instant of the plant's own grid (a substep's start for what acts on
the tanks, a measurement for a sensor) at which it has failed.

Metrics, of predictions ``end^(t)`` of the trial's end ``t_end`` made at times ``t``, with
remaining life ``r = t_end - t`` and its prediction ``r^ = end^ - t``; only predictions
made before the end count (``r > 0``), the first of them at ``t_P``:

- relative accuracy at lambda: ``1 - |r - r^| / r`` of the prediction at ``t_lambda =
  t_P + lambda (t_end - t_P)``, which is the first prediction made at or after it
  (progpy's ``alpha_lambda`` takes the same one; its ``relative_accuracy`` is this of
  the time-to-event distribution's mean);
- alpha-lambda: 1 when that prediction lies strictly inside ``r (1 - alpha)`` and
  ``r (1 + alpha)`` (progpy's ``percentage_in_bounds`` counts strictly inside; a
  prediction exactly on the bound fails, as it does there);
- prognostic horizon: ``t_end - t_i`` for the first ``t_i`` from which every prediction
  stays strictly inside those bounds (model.md). progpy's ``prognostic_horizon`` takes
  the first prediction that meets its criterion, whether or not the later ones do: the
  two agree wherever a series that has entered the bounds stays in them, and ours is
  progpy's of the predictions after the last one outside (tested against its values).
  NaN where the last prediction is outside.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .faults import TIME_TOLERANCE, Fault, Scenario, growth

#: The lambdas of the alpha-lambda test and the relative accuracy (trials.csv has 0.5; the
#: report the others) and the alphas of the test (trials.csv's ``alpha_lambda_10``, ``_20``).
LAMBDAS = (0.25, 0.5, 0.75)
ALPHAS = (0.1, 0.2)
#: The alpha of trials.csv's prognostic horizon: the stricter of the two, as the target's.
HORIZON_ALPHA = 0.1
#: A magnitude this close to its threshold has reached it (the last bits of a ramp's
#: fraction written in decimal).
THRESHOLD_TOLERANCE = 1e-12


@dataclass(frozen=True)
class Threshold:
    """How one kind of fault fails: its effective magnitude when healthy and at full size,
    and the side of ``limit`` on which it has failed."""

    healthy: float
    full: Callable[[Fault], float]
    limit: float
    rising: bool
    """True: failed at or above ``limit`` (in size, for a bias); False: at or below it."""

    def failed(self, magnitude: np.ndarray) -> np.ndarray:
        if self.rising:
            return np.abs(magnitude) >= self.limit - THRESHOLD_TOLERANCE
        return magnitude <= self.limit + THRESHOLD_TOLERANCE


#: The kinds that have a failure threshold (model.md), by name; stuck valves and stuck
#: sensors have none. ``pump_degraded`` is the kind that grows into ``pump_failure``.
THRESHOLDS = {
    "leak": Threshold(0.0, lambda f: 1.0 / f.value, 1.0 / 8.0, rising=True),
    "pump_failure": Threshold(1.0, lambda f: 0.0, 0.5, rising=False),
    "pump_degraded": Threshold(1.0, lambda f: f.value, 0.5, rising=False),
    "valve_degraded": Threshold(1.0, lambda f: f.value, 0.5, rising=False),
    "sensor_bias": Threshold(0.0, lambda f: f.value, 10.0, rising=True),
}


def magnitude(fault: Fault, times: np.ndarray) -> np.ndarray:
    """The fault's effective magnitude at each of ``times`` (the ground truth of wear, in
    ``THRESHOLDS``' units): healthy before its onset, ``phi`` (``faults.growth``) of the
    way to its full size while it grows (model.md's ``ramp=T``: each of these units is
    linear in ``phi``, a leak's drain ``phi / F`` included), at full size from then on."""
    threshold = THRESHOLDS[fault.kind]
    full = threshold.full(fault)
    grown = np.array([growth(fault, float(t)) for t in np.atleast_1d(times)])
    return np.where(grown == 1.0, full, threshold.healthy + grown * (full - threshold.healthy))


def trial_grid(end_time: float, plant_dt: float, control_period: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """(the start of every substep, every measurement) of a trial that ends at
    ``end_time``: the instants at which the plant applies its faults."""
    substeps = np.arange(round(end_time / plant_dt)) * plant_dt
    measurements = np.append(np.arange(int(end_time / control_period + TIME_TOLERANCE) + 1)
                             * control_period, end_time)
    return substeps, np.unique(measurements)


def crossing_time(scenario: Scenario, end_time: float, plant_dt: float,
                  control_period: float) -> float:
    """The first instant of a trial ending at ``end_time`` at which one of the scenario's
    faults has crossed its failure threshold (NaN: none does by then)."""
    substeps, measurements = trial_grid(end_time, plant_dt, control_period)
    found = []
    for fault in scenario.faults:
        threshold = THRESHOLDS.get(fault.kind)
        if threshold is None:
            continue
        grid = measurements if fault.sensor else substeps
        failed = np.flatnonzero(threshold.failed(magnitude(fault, grid)))
        if len(failed):
            found.append(float(grid[failed[0]]))
    return min(found, default=float("nan"))


# --- the metrics of a series of end-time predictions -------------------------------------

def _before_end(times: npt.ArrayLike, predicted: npt.ArrayLike,
                end_time: float) -> tuple[np.ndarray, np.ndarray]:
    """The predictions made before the end (remaining life > 0), in time order."""
    times, predicted = np.asarray(times, dtype=float), np.asarray(predicted, dtype=float)
    order = np.argsort(times, kind="stable")
    times, predicted = times[order], predicted[order]
    kept = times < end_time - TIME_TOLERANCE
    return times[kept], predicted[kept]


def _inside(times: np.ndarray, predicted: np.ndarray, end_time: float, alpha: float) -> np.ndarray:
    """Whether each prediction lies strictly inside ``r (1 -+ alpha)`` (progpy's bounds,
    ``t_end -+ alpha (t_end - t)`` on the event's time)."""
    reach = alpha * (end_time - times)
    return (predicted > end_time - reach) & (predicted < end_time + reach)


def at_lambda(times: np.ndarray, end_time: float, lam: float) -> int | None:
    """The index (among ``times``, in order, all before the end) of the prediction at
    ``t_lambda``: the first made at or after it (None: no prediction)."""
    if len(times) == 0:
        return None
    t_lambda = times[0] + lam * (end_time - times[0])
    later = np.flatnonzero(times >= t_lambda - TIME_TOLERANCE)
    return int(later[0]) if len(later) else None


def relative_accuracy(times: npt.ArrayLike, predicted: npt.ArrayLike, end_time: float,
                      lam: float) -> float:
    times, predicted = _before_end(times, predicted, end_time)
    i = at_lambda(times, end_time, lam)
    if i is None:
        return float("nan")
    remaining = end_time - times[i]
    return float(1.0 - abs(remaining - (predicted[i] - times[i])) / remaining)


def alpha_lambda(times: npt.ArrayLike, predicted: npt.ArrayLike, end_time: float, alpha: float,
                 lam: float) -> float:
    """1 or 0 (NaN: no prediction before the end)."""
    times, predicted = _before_end(times, predicted, end_time)
    i = at_lambda(times, end_time, lam)
    if i is None:
        return float("nan")
    return float(_inside(times[i:i + 1], predicted[i:i + 1], end_time, alpha)[0])


def prognostic_horizon(times: npt.ArrayLike, predicted: npt.ArrayLike, end_time: float,
                       alpha: float) -> float:
    """``t_end - t_i``, ``t_i`` the first time from which every prediction stays inside
    the alpha bounds (NaN: the last prediction is outside, or there is none)."""
    times, predicted = _before_end(times, predicted, end_time)
    inside = _inside(times, predicted, end_time, alpha)
    if len(inside) == 0 or not inside[-1]:
        return float("nan")
    outside = np.flatnonzero(~inside)
    first = int(outside[-1]) + 1 if len(outside) else 0
    return float(end_time - times[first])


def lambda_name(lam: float) -> str:
    """A lambda as the metrics' names write it (0.25 -> '25')."""
    return f"{round(lam * 100):d}"


def prognosis_metrics(times: npt.ArrayLike, predicted: npt.ArrayLike,
                      end_time: float) -> dict[str, float]:
    """Every metric of a trial's end-time predictions: ``prognosis_ra`` and
    ``alpha_lambda_10`` / ``_20`` at lambda 0.5 and ``prognostic_horizon`` (trials.csv),
    and the same at each other lambda (``prognosis_ra_l25``, ``alpha_lambda_10_l25``,
    ...: the report's)."""
    found = {}
    for lam in LAMBDAS:
        suffix = "" if lam == 0.5 else f"_l{lambda_name(lam)}"
        found[f"prognosis_ra{suffix}"] = relative_accuracy(times, predicted, end_time, lam)
        for alpha in ALPHAS:
            found[f"alpha_lambda_{lambda_name(alpha)}{suffix}"] = alpha_lambda(
                times, predicted, end_time, alpha, lam)
    found["prognostic_horizon"] = prognostic_horizon(times, predicted, end_time,
                                                     HORIZON_ALPHA)
    return found
