"""A sweep: one condition per arm (by its label: ``EvaluatedCondition.label``) and value
of one parameter (sensor noise sigma, sampling density rho), each with its summary row,
the limit at each value and how far above it each mean is.

What the paper's figures and the beyond section's figure and tables draw from; which
conditions make a sweep is said here (``noise_sweep``, ``density_sweep``, ``by_arm``),
and ``paper`` and ``beyond`` build theirs with it.
"""
from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from c130_bringup.analysis.limits import METRICS, Floor
from c130_bringup.analysis.results import Evaluated, EvaluatedCondition

#: {arm's label: {value of the swept parameter: its condition and summary row}}, the
#: arms by controller, then label
Points = dict[str, dict[float, Evaluated]]

Key = TypeVar("Key", bound=Hashable)


def first_by(pairs: Iterable[Evaluated], key: Callable[[EvaluatedCondition], Key]
             ) -> dict[Key, Evaluated]:
    """One condition per key (the first, in name order): repeats of a condition see the
    same seeds, so they are the same trials again, not more of them."""
    chosen: dict[Key, Evaluated] = {}
    for condition, row in pairs:
        chosen.setdefault(key(condition), (condition, row))
    return chosen


def _points(pairs: Iterable[Evaluated], kind: Callable[[EvaluatedCondition], str],
            x: Callable[[EvaluatedCondition], float]) -> Points:
    points: Points = {}
    chosen = first_by(pairs, lambda c: (kind(c), x(c))).values()
    for pair in sorted(chosen, key=lambda p: (p[0].controller, kind(p[0]))):
        points.setdefault(kind(pair[0]), {})[x(pair[0])] = pair
    return points


def noise_sweep(pairs: Iterable[Evaluated]) -> Points:
    """Per controller, its Table-1 conditions under sensor noise, by sigma."""
    found = _points([p for p in pairs if p[0].noise_mode == "sensor"
                     and p[0].family() == "table1"], lambda c: c.label, lambda c: c.noise)
    return {k: v for k, v in found.items() if len(v) > 1}


def density_sweep(pairs: Iterable[Evaluated]) -> Points:
    """MPC and online RL with epsilon = 0.2, noise-free, in the paper's setting and else
    at their defaults, by rho."""
    found = _points([p for p in pairs if p[0].noise == 0 and p[0].paper_setting
                     and set(p[0].changed()) <= {"density", "epsilon"} and (
        p[0].controller == "mpc" or (p[0].controller == "online_rl" and p[0].epsilon == 0.2))],
        lambda c: c.arm_label, lambda c: c.density)
    return {k: v for k, v in found.items() if len(v) > 1}


def by_arm(pairs: Iterable[Evaluated], mode: str) -> Points:
    """{label: {sigma: pair}} of the conditions the oracle told the truth on time, in one
    noise semantics: an arm with a parameter off its default is an arm of its own."""
    return _points([p for p in pairs if p[0].noise_mode == mode and not p[0].told],
                   lambda c: c.label, lambda c: c.noise)


@dataclass
class Sweep:
    """A sweep's points with, when it is drawn against the limit, the limit at each value
    and each mean's ratio to it."""

    points: Points
    floor: dict[float, dict[str, float]] = field(default_factory=dict)
    """At each value, by metric: the mean limit of its conditions (which share their
    trials' faults when the campaign's seeds are common, so they agree)."""
    closeness: dict[str, dict[float, dict[str, float | None]]] = field(default_factory=dict)
    """By arm, value and metric: the mean over the limit for the same trials (None where
    the limit is 0: no leak)."""

    @property
    def values(self) -> list[float]:
        return sorted({x for points in self.points.values() for x in points})


def against_limit(points: Points, floor: Floor) -> Sweep:
    """``points`` with the limit at each value and each mean's ratio to it."""
    at: dict[float, list[dict[str, float]]] = {}
    closeness: dict[str, dict[float, dict[str, float | None]]] = {}
    for kind, series in points.items():
        for x, (condition, row) in series.items():
            best = floor(condition)
            at.setdefault(x, []).append(best)
            closeness.setdefault(kind, {})[x] = {
                metric: row[f"{metric}_mean"] / best[metric] if best[metric] > 0 else None
                for metric in METRICS}
    means = {x: {metric: float(np.mean([f[metric] for f in found])) for metric in METRICS}
             for x, found in at.items()}
    return Sweep(points, means, closeness)
