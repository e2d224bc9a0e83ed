"""Time through the graph (model.md, "Time"): the plant in substeps, a measurement every
control period, commands applying after their delay and their charged compute, and the
bag's record of when each applied (/fuel/applied); through DDS equal to in-process trial
for trial where nothing charges wall-clock time."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.campaign.in_process import simulate_trial
from c130_bringup.experiment.conditions import Condition
from c130_bringup.experiment.config import load_campaign
from c130_bringup.graph import processes
from c130_fuel_sim import faults
from graph_helpers import campaign_and_evaluate, evaluated_rows

CONDITIONS = [
    {"controller": "all_open", "plant_dt": 0.25, "control_period": 1.0,
     "command_delay": 0.6},
    {"controller": "mpc", "plant_dt": 0.5, "control_period": 1.0, "noise": 0.02},
    {"controller": "mpc", "command_delay": 1.0},
    {"controller": "none", "plant_dt": 0.25, "control_period": 0.5},
]


def run(config, out, transport):
    campaign_and_evaluate(config, out, transport)
    return evaluated_rows(out)


@pytest.fixture(scope="module")
def timed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("timed")
    config = tmp / "timed.yaml"
    config.write_text(yaml.safe_dump({"trials": 2, "seed": 4, "faults": ["leak T2", 3],
                                      "fault_draw": "sequential", "conditions": CONDITIONS}))
    return config, run(config, tmp / "dds", "dds"), run(config, tmp / "in", "in-process"), tmp


def test_at_another_period_and_delay_dds_equals_in_process_trial_for_trial(timed):
    _, dds, in_process, _ = timed
    assert dds == in_process
    assert {row["duration"] for row in dds} != {row["steps"] for row in dds}  # in time


def test_the_bag_records_when_each_command_applied_on_the_substep_grid(timed):
    config, _, _, tmp = timed
    for condition in load_campaign(config).conditions:
        for transport in ("dds", "in"):
            trials = recorded_trials(Bag(tmp / transport / condition.name / "bag"))
            for trial in trials:
                decided, due, applied, charged = trial.applied.T
                steps = int(trial.ended["steps"])
                assert len(trial.applied) == steps, condition.name
                np.testing.assert_allclose(decided, np.arange(steps) * condition.period,
                                           atol=1e-9)
                np.testing.assert_allclose(due, decided + condition.command_delay, atol=1e-9)
                assert np.all(charged == 0.0)
                done = ~np.isnan(applied)  # the last commands may not apply before the end
                expected = np.ceil(due / condition.dt - faults.TIME_TOLERANCE) * condition.dt
                np.testing.assert_allclose(applied[done], expected[done], atol=1e-9)
                end = float(trial.ended["duration"])
                assert np.all(expected[~done] >= end - 1e-9), condition.name
                # the true levels of every substep, the measurements every period
                assert len(trial.true_levels) == int(trial.ended["substeps"]) + 1
                assert math.isclose(end, int(trial.ended["substeps"]) * condition.dt)


def test_charged_compute_delays_each_command_by_its_own_decision_time(tmp_path):
    """A command waits ``compute_scale`` times its decision's time (what its controller
    reported on /controller/decisions) after its measurement, through DDS."""
    config = tmp_path / "charged.yaml"
    config.write_text(yaml.safe_dump({"trials": 2, "seed": 4, "faults": ["leak T2"],
                                      "fault_draw": "sequential", "conditions": [
                                          {"controller": "mpc", "horizon": 2,
                                           "plant_dt": 0.1, "compute_scale": 50.0}]}))
    run(config, tmp_path / "dds", "dds")
    (condition,) = load_campaign(config).conditions
    bag = Bag(tmp_path / "dds" / condition.name / "bag")
    for trial in recorded_trials(bag):
        decided, due, applied, charged = trial.applied.T
        decision_ms = trial.decisions[~np.isnan(trial.decisions).any(axis=1), 1]
        np.testing.assert_allclose(charged, 50.0 * decision_ms / 1e3, rtol=1e-12)
        np.testing.assert_allclose(due, np.maximum.accumulate(decided + charged), atol=1e-9)
        assert np.all(charged > 0)
        done = ~np.isnan(applied)
        np.testing.assert_allclose(
            applied[done], np.ceil(due[done] / 0.1 - faults.TIME_TOLERANCE) * 0.1, atol=1e-9)


def test_bringup_runs_a_trial_in_time_and_budget_as_the_in_process_loop_does(tmp_path,
                                                                            domain_id):
    """One-step MPC (64 evaluations a decision) given 5,000: anytime, it looks deeper."""
    bag = tmp_path / "one" / "bag"
    result = processes.run(["ros2", "run", "c130_bringup", "bringup", "--controller", "mpc",
                            "--fault", "2", "--plant-dt", "0.25", "--control-period", "1",
                            "--command-delay", "0.5", "--evaluation-budget", "5000",
                            "--bag", str(bag)], 120,
                           env={"ROS_DOMAIN_ID": str(domain_id)})
    assert result.returncode == 0, result.stderr
    (trial,) = recorded_trials(Bag(bag))
    condition = Condition(0, "mpc", dt=0.25, control_period=1.0, command_delay=0.5,
                          params=(("evaluation_budget", 5000),))
    expected = simulate_trial(condition, 2, 0, 0)
    np.testing.assert_array_equal(trial.true_levels, expected.true_levels)
    spent = trial.decisions[~np.isnan(trial.decisions).any(axis=1), 2]
    assert 64 < spent.max() <= 5000
    assert f"{int(trial.ended['steps'])} steps ({float(trial.ended['duration']):g} s)" \
        in result.stdout
    decided, due, _, _ = trial.applied.T
    np.testing.assert_allclose(due - decided, 0.5, atol=1e-9)


@pytest.mark.parametrize("flags, refusal", [
    (["--plant-dt", "0.1", "--control-period", "0.35"],
     "--control-period: control_period 0.35 is not a whole multiple of plant_dt 0.1"),
    (["--command-delay", "-1"], "--command-delay: -1.0 is outside [0.0, 3600.0]"),
    (["--noise", "0.05", "--noise-mode", "process", "--plant-dt", "0.5"],
     "--plant-dt: process noise (the authors' semantics) is defined at the paper's period"),
    (["--command", "sleep 60", "--compute-scale", "10"],
     "--compute-scale: needs the controller's decision times"),
    (["--evaluation-budget", "-1"], "--evaluation-budget -1: must be 0 (no budget) or more"),
])
def test_bringup_refuses_a_time_it_cannot_run_before_it_starts_a_node(tmp_path, flags, refusal):
    args = ["--controller", "mpc"] if "--command" not in flags else []
    result = processes.run(["ros2", "run", "c130_bringup", "bringup", *args, *flags,
                            "--bag", str(tmp_path / "b")], 60)
    assert result.returncode == 2, result.stderr
    assert refusal in result.stderr
    assert not (tmp_path / "b").exists()


def test_a_realtime_campaign_through_dds_records_its_delays_and_the_report_tables_them(
        tmp_path):
    """MPC N = 3 (tens of ms a decision) on the wall clock at 20 simulated seconds a wall
    second (a substep of 0.25 every 12.5 ms, a measurement every 50 ms): a command applies
    at the first substep after it arrives, on the substep grid, no earlier than its
    measurement and for some substeps later; the report's realtime table gives the delays
    trials.csv measured, over the trials that missed deadlines too."""
    config = tmp_path / "realtime.yaml"
    config.write_text(yaml.safe_dump({"trials": 2, "seed": 4, "faults": ["leak T2"],
                                      "conditions": [{"controller": "mpc", "horizon": 3,
                                                      "plant_dt": 0.25, "control_period": 1.0,
                                                      "mode": "realtime",
                                                      "rate": 20}]}))
    rows = run(config, tmp_path / "out", "dds")
    assert len(rows) == 2 and all(row["outcome"] == "completed" for row in rows)
    for row in rows:
        assert 0.0 < float(row["mean_applied_delay"]) <= float(row["max_applied_delay"])
        assert float(row["max_applied_delay"]) >= 0.25
    (trial, _) = recorded_trials(Bag(next((tmp_path / "out").glob("00_*")) / "bag"))
    decided, due, applied, _ = trial.applied.T
    done = ~np.isnan(applied)
    # how many apply is the machine's pace (6 of a trial's 25 once, on a loaded one)
    assert done.sum() >= 2 and np.all(applied[done] >= decided[done])
    np.testing.assert_allclose(applied[done] / 0.25, np.round(applied[done] / 0.25),
                               atol=1e-9)  # on the substep grid
    report = (tmp_path / "out" / "report.md").read_text()
    assert "### Realtime: how late the commands applied" in report
    mean = np.mean([float(row["mean_applied_delay"]) for row in rows])
    assert f"| MPC N=3, dt=0.25, period=1, realtime=20 | 20 | 1 | 2 | {mean:.3f}" in report
