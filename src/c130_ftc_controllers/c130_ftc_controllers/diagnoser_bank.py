"""The diagnoser's bank, compiled: one pass of every hypothesis's filter over a
measurement (``diagnoser`` builds the bank and decides; this only computes). Each filter
predicts with the plant's own kernel (``model.state_step``), through the substeps of the
control period with the valves applied in each, and scores the reading by its
likelihood under the hypothesis's sensors.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from c130_fuel_sim import model

#: Sensor modes in the bank.
WORKING, BIASED, STUCK = 0, 1, 2
#: Step of the finite differences that give the model's Jacobian.
_JACOBIAN_STEP = 1e-6


@njit(cache=True)
def _log_normal(innovation, spread) -> float:
    return -0.5 * (innovation * innovation / spread + math.log(2 * math.pi * spread))


@njit(cache=True)
def _log_reading_cut(expected, spread) -> float:
    """The log of the chance that a reading of mean ``expected`` and variance ``spread``
    falls at or below 0, where a biased sensor's reading is cut (its tail's asymptote
    where the chance underflows)."""
    x = expected / math.sqrt(spread)
    if x < 30.0:
        return math.log(0.5 * math.erfc(x / math.sqrt(2.0)))
    return -0.5 * x * x - math.log(x * math.sqrt(2.0 * math.pi))


@njit(cache=True)
def _grown(fixed, slopes, origins, spans, h, time, out) -> None:
    """Hypothesis ``h``'s effects on a substep that starts at ``time``, into ``out``: its
    abrupt faults' (``fixed``) and each of its growing faults' (``slopes``: their change
    per unit time) grown since its onset (``origins``) for at most its ramp (``spans``)."""
    out[:] = fixed[h]
    for r in range(slopes.shape[1]):
        grown = min(max(time - origins[h, r], 0.0), spans[h, r])
        if grown > 0.0:
            out += slopes[h, r] * grown


@njit(cache=True)
def _across(levels, valves, fixed, slopes, origins, spans, h, start, dt, out, scratch,
            effects) -> None:
    """The state after the substeps of ``valves`` (one row each, the first at time
    ``start``) from ``levels`` under hypothesis ``h``, into ``out`` (``scratch``: a
    state's room, ``effects``: a hypothesis's effects' room)."""
    scratch[:] = levels
    for j in range(valves.shape[0]):
        _grown(fixed, slopes, origins, spans, h, start + j * dt, effects)
        model.state_step(scratch, valves[j], effects, dt, out)
        scratch[:] = out


@njit(cache=True)
def observe_bank(levels, variance, fixed, slopes, origins, spans, start, sense, bias,
                 bias_var, cross, samples, held, cusum, tested, started, z, valves, step, dt,
                 q, sigma, floor, threshold, bias_prior_var, totals) -> int:
    """One measurement through the whole bank, in place: each filter's prediction (the
    plant's kernel under its hypothesis, through the substeps of ``valves``, one row each:
    a control period from time ``start``; the hypothesis's effects ``_grown``), the
    likelihood of ``z``, its correction, the test against the base (row 0), and the
    restart of every hypothesis whose test says it did no better than the base. ``q``:
    the model error's variance over the period. Returns the model evaluations (a state
    advanced one period each)."""
    n, tanks = levels.shape
    predicted = np.empty(tanks)
    scratch = np.empty(tanks)
    effects = np.empty(fixed.shape[1:])
    base = np.empty(tanks)  # the base's (row 0's) log-likelihood of each reading
    evaluations = 0
    fresh = np.zeros(n, dtype=np.bool_)
    # How an error in one tank's estimate reaches every tank in a period (the conduit mixes
    # the open tanks, a side short of fuel draws from the other): the base's Jacobian, by
    # finite differences of the kernel, stands for every hypothesis's.
    squared = np.zeros((tanks, tanks))
    keeps = np.ones(tanks)  # its diagonal: how much of a tank's own error it keeps
    if step > 0:
        at, moved = levels[0].copy(), np.empty(tanks)
        _across(at, valves, fixed, slopes, origins, spans, 0, start, dt, predicted, scratch,
                effects)
        for j in range(tanks):
            at[j] += _JACOBIAN_STEP
            _across(at, valves, fixed, slopes, origins, spans, 0, start, dt, moved, scratch,
                    effects)
            at[j] -= _JACOBIAN_STEP
            for i in range(tanks):
                slope = (moved[i] - predicted[i]) / _JACOBIAN_STEP
                squared[i, j] = slope * slope
                if i == j:
                    keeps[i] = slope
        evaluations += tanks + 1
    for h in range(n):
        if step > 0:
            _across(levels[h], valves, fixed, slopes, origins, spans, h, start, dt, predicted,
                    scratch, effects)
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
                c = keeps[i] * cross[h, i]
            else:
                spread_in, c = variance[h, i], cross[h, i]
            # a level the model clips to 0 (an empty tank) is no surer than the model: an
            # empty tank reads exactly 0, and a hypothesis that happens to clip there must
            # not win over one that predicts a trace
            if p > 0.0:
                v = spread_in
            else:
                v, c = q, 0.0
            noise = (sigma * max(p, 0.0)) ** 2 + floor
            mode = sense[h, i]
            if mode == STUCK and math.isnan(held[h, i]):
                # a sensor sticks at the reading it makes: that reading is a working
                # sensor's (scored as one, under the hypothesis's own model), and it holds
                # it from the next on
                held[h, i] = z[i]
                fresh[h] = True
                mode = WORKING
            if mode == BIASED:
                # level and bias filtered jointly: the bias is a constant of unknown prior
                # (mean 0, variance bias_prior_var), so its first reading is scored by how
                # likely any bias made it, and only the model tells the level from the bias
                b, w = bias[h, i], bias_var[h, i]
                expected = p + b
                spread = v + w + 2.0 * c + noise
                if z[i] <= 0.0:
                    # cut at 0: the chance of a reading at or below it, times what any
                    # reading a hypothesis makes certain scores (a stuck sensor's repeat,
                    # an empty tank's 0): the model's own error
                    loglik = _log_reading_cut(expected, spread) + _log_normal(0.0, q + floor)
                    levels[h, i], variance[h, i], cross[h, i] = max(p, 0.0), v, c
                else:
                    innovation = z[i] - expected
                    loglik = _log_normal(innovation, spread)
                    to_level, to_bias = (v + c) / spread, (w + c) / spread
                    levels[h, i] = max(p + to_level * innovation, 0.0)
                    bias[h, i] = b + to_bias * innovation
                    variance[h, i] = max(v - to_level * (v + c), 0.0)
                    bias_var[h, i] = max(w - to_bias * (w + c), 0.0)
                    cross[h, i] = c - to_level * (w + c)
                    samples[h, i] += 1
            elif mode == STUCK:
                # a stuck sensor repeats its reading exactly, but the level it is held
                # against is no surer than the model: a tank whose level does not move
                # reads the same either way, and must not look stuck
                loglik = _log_normal(z[i] - held[h, i], q + floor)
                levels[h, i], variance[h, i] = max(p, 0.0), v
            else:
                spread = v + noise
                innovation = z[i] - p
                loglik = _log_normal(innovation, spread)
                gain = v / spread
                levels[h, i] = max(p + gain * innovation, 0.0)
                variance[h, i] = (1.0 - gain) * v
            if h == 0:
                base[i] = loglik
            total += loglik
        totals[h] = total
    for h in range(1, n):
        score = cusum[h] + totals[h] - totals[0]
        if tested[h]:
            # an alternative to the last announcement, carried over with its own onset:
            # Wald's test against it, both ways; rejected, it is a Page test again
            if score > -threshold:
                cusum[h] = score
                continue
            tested[h] = False
            score = 0.0
        cusum[h] = max(0.0, score)
        if cusum[h] <= 0.0 and not fresh[h]:
            # Page's test at 0: the hypothesis starts again from the base, its fault (if it
            # comes) later; a sensor fault of its own is estimated anew
            levels[h] = levels[0]
            variance[h] = variance[0]
            for i in range(tanks):
                if sense[h, i] == sense[0, i]:
                    bias[h, i], bias_var[h, i] = bias[0, i], bias_var[0, i]
                    cross[h, i], samples[h, i] = cross[0, i], samples[0, i]
                    held[h, i] = held[0, i]
                else:
                    bias[h, i], bias_var[h, i], cross[h, i] = 0.0, bias_prior_var, 0.0
                    samples[h, i] = 0
                    held[h, i] = np.nan
            started[h] = step + 1
    return evaluations
