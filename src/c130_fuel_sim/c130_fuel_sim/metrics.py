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


def trial_metrics(true_levels) -> dict[str, float]:
    series = imbalance_series(true_levels)
    return {"steps": len(series) - 1, "max_imbalance": max_imbalance(series),
            "total_imbalance": total_imbalance(series)}
