"""``campaign --executor ray``: the jobs as Ray actors on a local Ray instance, their
conditions' directories back under --out, resumable as ever."""
import csv
import json

import numpy as np

from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.campaign.in_process import simulate_trial
from c130_bringup.experiment.config import load_campaign
from c130_bringup.graph import processes
from test_campaign import SMOKE, TRANSPORT_FREE, campaign


def ray_campaign(config, out, transport, jobs=2):
    return processes.run(["ros2", "run", "c130_bringup", "campaign", "--config", str(config),
                          "--out", str(out), "--jobs", str(jobs), "--transport", transport,
                          "--executor", "ray"], 600)


def trials_csv(directory):
    result = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(directory)], 120)
    assert result.returncode == 0, result.stderr
    return [{k: row[k] for k in TRANSPORT_FREE}
            for row in csv.DictReader(open(directory / "trials.csv"))]


def test_in_process_conditions_on_ray_jobs_equal_a_local_run_and_resume(tmp_path):
    result = ray_campaign(SMOKE, tmp_path / "ray", "in-process")
    assert result.returncode == 0, result.stderr
    local = campaign(SMOKE, tmp_path / "local", transport="in-process")
    assert local.returncode == 0, local.stderr
    ray_trials, local_trials = trials_csv(tmp_path / "ray"), trials_csv(tmp_path / "local")
    planned = load_campaign(SMOKE)
    assert len(ray_trials) == sum(c.trials for c in planned.conditions)
    assert ray_trials == local_trials
    again = ray_campaign(SMOKE, tmp_path / "ray", "in-process")
    assert again.returncode == 0, again.stderr
    for condition in load_campaign(SMOKE).conditions:
        assert f"{condition.name}: kept (identity unchanged)" in again.stderr


def test_a_ray_jobs_dds_graph_serves_its_conditions_and_sends_back_their_logs(tmp_path):
    config = tmp_path / "three.yaml"
    config.write_text("trials: 2\nseed: 3\nfaults: [1, 2]\nfault_draw: sequential\n"
                      "conditions:\n  - {controller: mpc}\n  - {controller: all_open, "
                      "noise: 0.05}\n  - {controller: mpc, noise: 0.05}\n")
    result = ray_campaign(config, tmp_path / "out", "dds", jobs=1)
    assert result.returncode == 0, result.stderr
    loaded = load_campaign(config)
    domains = set()
    for condition in loaded.conditions:
        directory = tmp_path / "out" / condition.name
        record = json.loads((directory / "condition.json").read_text())
        assert (record["status"], record["transport"], record["logs"]) == \
            ("complete", "dds", "logs")  # relative to the condition's directory
        domains.add(record["domain_id"])
        # one graph for the job: one plant for the three conditions
        assert (directory / "logs" / "plant.log").exists()
        assert not (directory / "logs" / "plant-1.log").exists()
        bag = Bag(tmp_path / "out" / condition.name / "bag")
        recorded = recorded_trials(bag)
        assert [t.number for t in recorded if t.ended] == [0, 1], (  # both trials, whole
            condition.name, bag.complete, [(t.number, t.ended is not None,
                                            len(t.true_levels)) for t in recorded])
        for trial in recorded:
            expected = simulate_trial(condition, trial.scenario, int(trial.ended["seed"]),
                                      loaded.seed)
            np.testing.assert_array_equal(trial.true_levels, expected.true_levels)
    assert len(domains) == 1


def test_an_address_without_ray_is_refused(tmp_path):
    result = processes.run(["ros2", "run", "c130_bringup", "campaign", "--config", str(SMOKE),
                            "--out", str(tmp_path), "--address", "auto"], 60)
    assert result.returncode == 2 and "--address needs --executor ray" in result.stderr
