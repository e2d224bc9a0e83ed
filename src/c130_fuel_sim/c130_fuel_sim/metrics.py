"""The paper's performance metrics, on the true levels of one trial (model.md)."""
from __future__ import annotations

import numpy as np

from . import model


def imbalance_series(true_levels) -> np.ndarray:
    """D_0 ... D_K: the imbalance of every state of the trial, the initial one included."""
    return model.imbalance(np.asarray(true_levels, dtype=float).reshape(-1, model.N_TANKS))


def max_imbalance(series) -> float:
    return float(np.max(series))


def total_imbalance(series) -> float:
    """Trapezoidal integral of the series with unit spacing (one step)."""
    series = np.asarray(series, dtype=float)
    return float(np.sum((series[1:] + series[:-1]) / 2.0))


def stranded_fuel(true_levels) -> float:
    """The fuel left in the tanks at the trial's end (its last state): about 0-5 when every
    pump works, what a failed pump kept from the engines otherwise (model.md)."""
    levels = np.asarray(true_levels, dtype=float).reshape(-1, model.N_TANKS)
    return float(model.total_fuel(levels[-1])) if len(levels) else float("nan")


def trial_metrics(true_levels) -> dict[str, float]:
    series = imbalance_series(true_levels)
    return {"steps": len(series) - 1, "max_imbalance": max_imbalance(series),
            "total_imbalance": total_imbalance(series),
            "stranded_fuel": stranded_fuel(true_levels)}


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


def mean_ci95(values) -> tuple[float, float, float]:
    """(mean, low, high): the mean with its 95% t confidence interval."""
    values = np.asarray(values, dtype=float)
    mean = float(values.mean()) if len(values) else float("nan")
    if len(values) < 2:
        return mean, float("nan"), float("nan")
    half = t_975(len(values) - 1) * float(values.std(ddof=1)) / np.sqrt(len(values))
    return mean, mean - half, mean + half
