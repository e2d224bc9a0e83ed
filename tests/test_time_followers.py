"""The estimator and the diagnoser nodes in time (model.md, "Time"): at a control period
of substeps, with commands applying late, each follows the plant as the in-process
harness does, trial for trial: every estimate and every verdict the same through DDS as
in-process, and so every row of trials.csv."""
from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest
import yaml

from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.experiment.config import load_campaign
from c130_fuel_sim import protocol
from graph_helpers import campaign_and_evaluate, evaluated_rows

FOLLOWED = {"estimator": "kalman", "diagnosis": "diagnoser"}
CONDITIONS = [
    {"controller": "mpc", "plant_dt": 0.25, "control_period": 1.0, "command_delay": 0.5,
     "noise": 0.02, **FOLLOWED},
    {"controller": "mpc", "plant_dt": 0.25, "control_period": 0.5, "command_delay": 0.75,
     **FOLLOWED},
]
FAULTS = ["leak T2 onset=2.25", "sensor_stuck T4 onset=1.5 + leak T1", "none"]


def run(config, out, transport):
    campaign_and_evaluate(config, out, transport)
    return evaluated_rows(out)


def followed(bag_dir) -> tuple[dict, dict]:
    """Per trial frame, the estimates (stamp and levels) and the verdicts (decided step and
    scenario) the bag holds."""
    estimates = defaultdict(list)
    for item in Bag(bag_dir).messages([protocol.ESTIMATED_LEVELS]):
        estimates[item.message.header.frame_id].append(
            (protocol.stamp_ns(item.message.header.stamp), *item.message.position))
    verdicts = {trial.number: [(v.get("decided_step"), v["scenario"]) for v in trial.diagnoses]
                for trial in recorded_trials(Bag(bag_dir))}
    return {frame: np.array(rows) for frame, rows in estimates.items()}, verdicts


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("followers")
    config = tmp / "followers.yaml"
    config.write_text(yaml.safe_dump({"trials": 3, "seed": 6, "faults": FAULTS,
                                      "fault_draw": "sequential", "conditions": CONDITIONS}))
    return config, run(config, tmp / "dds", "dds"), run(config, tmp / "in", "in-process"), tmp


def test_at_another_period_and_delay_dds_equals_in_process_trial_for_trial(campaign):
    _, dds, in_process, _ = campaign
    assert dds == in_process
    assert [row["isolated"] for row in dds] == ["1"] * len(dds)  # a finding to compare


def test_every_estimate_and_verdict_is_the_in_process_ones(campaign):
    config, _, _, tmp = campaign
    for condition in load_campaign(config).conditions:
        (dds_estimates, dds_verdicts), (estimates, verdicts) = (
            followed(tmp / transport / condition.name / "bag") for transport in ("dds", "in"))
        assert dds_verdicts == verdicts and len(verdicts) == 3, condition.name
        assert dds_estimates.keys() == estimates.keys() and len(estimates) == 3
        for frame, rows in estimates.items():
            np.testing.assert_array_equal(dds_estimates[frame], rows, err_msg=frame)
        # one estimate a measurement: every period, and the trial's end
        for trial in recorded_trials(Bag(tmp / "dds" / condition.name / "bag")):
            frame = protocol.trial_frame(trial.number, trial.started["run"],
                                         int(trial.stamps[0]))
            assert len(estimates[frame]) == int(trial.ended["steps"]) + 1, frame
