"""What the sensors can tell apart, generated from the model (no ROS): for each single
fault the diagnoser's bank tries, and for the faults of wear it does not try yet
(``WEAR``: degraded pumps, and faults that grow), the first step at which it changes a
measurement, and which other faults read the same, under reference
ways of flying the trial.

A fault is *detectable* from the first step its noiseless measurements differ from the
fault-free trial's under the same valves, and two faults are *indistinguishable* while
their measurements agree: no diagnoser, however good, can tell them apart before that
(the structural view of the Fault Diagnosis Toolbox, computed here by simulation since
the model is piecewise affine). Both depend on how the valves are flown: a valve stuck
closed is invisible while it is commanded closed; a stuck sensor on a tank that is not
being drained reads what the tank holds; a pump failure hides while the tank before it
in the pump order still feeds its engine.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from c130_fuel_sim import faults, model
from c130_fuel_sim.plant import FuelPlant

from .diagnoser import single_faults

#: Reference policies: the valves a trial is flown with (a step's action number).
POLICIES = {"all closed": lambda levels, k: model.ACTIONS[0],
            "all open": lambda levels, k: model.ACTIONS[-1],
            "V1 VLA V3 open": lambda levels, k: model.ACTIONS[0b101010]}
#: Measurements equal to this (level units) are the same reading.
SAME = 1e-9
#: The faults of wear (model.md, "Wear") the table holds, on each component: a pump at
#: half capacity (the default: one engine's demand) and at a quarter, and each kind that
#: grows, over ten time units (a third of a trial), at its default magnitude, a pump that
#: fails (c = 0).
WEAR = ("pump_degraded {}", "pump_degraded {} c=0.25", "leak {} ramp=10",
        "pump_degraded {} c=0 ramp=10", "valve_degraded {} ramp=10", "sensor_bias {} ramp=10")


def wear_faults() -> tuple[faults.Fault, ...]:
    """The faults of ``WEAR``, from the start, on each component of their kind."""
    found: list[faults.Fault] = []
    for text in WEAR:
        kind = faults.KIND_BY_NAME[text.split()[0]]
        found += [faults.parse(text.format(component)).faults[0]
                  for component in kind.components]
    return tuple(found)


@dataclass(frozen=True)
class Visibility:
    fault: str
    """The fault (canonical), from the start."""
    first_step: dict[str, int | None]
    """Per policy: the first step whose measurement it changes (None: never, in a trial)."""
    confused: dict[str, tuple[str, ...]]
    """Per policy: the other faults whose measurements equal its own for the whole trial
    (beside it, 'none' if it is never visible)."""


def table(policies=POLICIES) -> list[Visibility]:
    """Every single fault of the diagnoser's bank (magnitudes at their defaults), by kind
    and component, then the faults of wear."""
    candidates = [f for f in single_faults(()) if f.magnitude in (None, f.spec.default)]
    candidates += wear_faults()
    found = {}
    for name, policy in policies.items():
        series = {str(faults.Scenario((f,))): _measured(faults.Scenario((f,)), policy)
                  for f in candidates}
        series["none"] = _measured(faults.NO_FAULT, policy)
        found[name] = series
    rows = []
    for fault in candidates:
        label = str(faults.Scenario((fault,)))
        first, confused = {}, {}
        for name, series in found.items():
            mine, healthy = series[label], series["none"]
            first[name] = _first_difference(mine, healthy)
            confused[name] = tuple(other for other, theirs in series.items()
                                   if other != label and _first_difference(mine, theirs) is None)
        rows.append(Visibility(label, first, confused))
    return rows


def _measured(scenario, policy) -> np.ndarray:
    plant = FuelPlant(scenario=scenario)
    levels = [plant.measure()]
    while not plant.done:
        plant.step(policy(levels[-1], plant.step_index))
        levels.append(plant.measure())
    return np.array(levels)


def _first_difference(a: np.ndarray, b: np.ndarray) -> int | None:
    """The first step at which two measurement series differ (None: never; a series
    that ends first differs where the other goes on)."""
    n = min(len(a), len(b))
    differs = np.abs(a[:n] - b[:n]).max(axis=1) > SAME
    if differs.any():
        return int(np.argmax(differs))
    return None if len(a) == len(b) else n


def by_kind(rows: list[Visibility]) -> list[tuple[str, dict[str, str], str]]:
    """(kind, with the settings its rows share, e.g. ``leak ramp=10``; per policy the range
    of first visible steps over its components, and what reads the same whatever the
    valves do): the table's summary for a report."""
    kinds = {}
    for row in rows:
        kind, _, *settings = row.fault.split()
        kinds.setdefault(" ".join([kind, *settings]), []).append(row)
    summary = []
    for kind, group in kinds.items():
        steps = {}
        for name in group[0].first_step:
            seen = [r.first_step[name] for r in group]
            visible = [s for s in seen if s is not None]
            never = len(seen) - len(visible)
            text = (f"{min(visible)}-{max(visible)}" if visible and min(visible) != max(visible)
                    else str(visible[0]) if visible else "never")
            steps[name] = text + (f" ({never} of {len(seen)} never)" if never and visible
                                  else "")
        invisible = [r.fault.split()[1] for r in group
                     if all("none" in r.confused[n] for n in r.confused)]
        alike = sorted({" ~ ".join(sorted((r.fault, other))) for r in group
                        for other in set.intersection(*(set(r.confused[n]) for n in r.confused))
                        if other != "none" and r.fault.split()[1] not in invisible})
        notes = ([f"{', '.join(invisible)}: invisible under all three"] if invisible else []) \
            + alike
        summary.append((kind, steps, "; ".join(notes)))
    return summary
