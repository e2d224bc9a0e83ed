"""The diagnoser's one threshold traded between detection delay and false alarms: our
diagnoser replayed, open loop, at each of ``THRESHOLDS`` over the measurements and valves
recorded in the bags of one diagnoser condition per noise level (the trials were flown
with the threshold they were run at).

The one computation of the report that reads the bags again (their inputs, which the
records do not keep); ``evaluation`` runs one ``curve`` per noise level, side by side in
its pool.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from c130_bringup.analysis.results import Evaluated, EvaluatedCondition
from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import condition_bags, recorded_inputs
from c130_fuel_sim import faults, metrics
from c130_ftc_controllers.diagnoser import Diagnoser, DiagnoserConfig

#: Thresholds (nats) the diagnoser is replayed at.
THRESHOLDS = (2.0, 4.0, 8.0, 12.0, 24.0, 48.0)
#: (threshold, median detection delay in steps, share of trials with a false alarm)
Curve = list[tuple[float, float, float]]
#: What one ``curve`` is given: the condition's bag directories, its trials (number,
#: true scenario) and the sensor noise.
Task = tuple[list[Path], list[tuple[int, str]], float]


def tasks(directory: Path, pairs: list[Evaluated]) -> dict[float, Task]:
    """Per sensor noise sigma, the replay of the first condition our diagnoser told: the
    measurements it was given (a user's diagnoser's conditions flew under another
    diagnoser's word)."""
    chosen: dict[float, EvaluatedCondition] = {}
    for condition, _ in pairs:
        if condition.diagnosis.by_diagnoser and not condition.diagnoser_command \
                and condition.noise_mode == "sensor":
            chosen.setdefault(condition.noise, condition)
    return {sigma: (condition_bags(directory / condition.name),
                    [(t.trial, t.fault) for t in condition.trials], sigma)
            for sigma, condition in sorted(chosen.items())}


def _replay(threshold: float, sigma: float, scenario: str,
            inputs: tuple[np.ndarray, np.ndarray]) -> dict[str, Any]:
    """The diagnosis metrics of one trial's inputs told to a fresh diagnoser."""
    core = Diagnoser(DiagnoserConfig(threshold=threshold, sensor_noise_sigma=sigma))
    told = [(core.told.decided_step, core.told.scenario)]
    for k, (z, valves) in enumerate(zip(*inputs)):
        said = core.observe(z, valves, k)
        told.append((said.decided_step, said.scenario))
    return metrics.diagnosis_metrics(faults.parse(scenario), told)


def curve(bag_dirs: list[Path], trials: list[tuple[int, str]], sigma: float) -> Curve:
    """The trade-off over the trials of one condition (those whose inputs its bags hold)."""
    inputs: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for bag_dir in bag_dirs:
        inputs.update(recorded_inputs(Bag(bag_dir)))
    replayed = [(number, fault) for number, fault in trials if number in inputs]
    found = []
    for threshold in THRESHOLDS:
        scores = [_replay(threshold, sigma, fault, inputs[number]) for number, fault in replayed]
        delays = [d["detection_delay_steps"] for d in scores
                  if d["detection_delay_steps"] != "" and d["detection_delay_steps"] >= 0]
        found.append((threshold, float(np.median(delays)) if delays else float("nan"),
                      float(np.mean([d["false_alarm"] for d in scores]))))
    return found
