"""Nothing lost over DDS in a long run: thousands of short trials and several condition
switches through one job's graph, and every trial that started has exactly one end event
in its condition's bag, one record in the campaign's results (the trial client's account)
and its announcements in the bag, counted exactly."""
from __future__ import annotations

import json
from collections import Counter

import yaml

from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.experiment.config import load_campaign
from c130_bringup.graph import processes
from c130_fuel_sim import protocol

#: Every tank drains ten times its level a second: the trial ends after one step, so a
#: trial is its restart, two events, two announcements and two states.
DRAINED = " + ".join(f"leak {tank} F=0.1" for tank in ("T1", "T2", "TLA", "TRA", "T3", "T4"))
TRIALS = 400
#: Conditions that two jobs' graphs serve in turn (each a new run, a new bag; the
#: controller's kind changes, so some switches start a new controller process).
CONDITIONS = [{"controller": "none"}, {"controller": "all_open"},
              {"controller": "all_open", "noise": 0.01}, {"controller": "none", "noise": 0.02},
              {"controller": "none", "noise": 0.01}, {"controller": "all_open", "noise": 0.02}]


def test_every_started_trial_of_a_long_dds_run_has_its_end_once_everywhere(tmp_path):
    config = tmp_path / "long.yaml"
    config.write_text(yaml.safe_dump({"trials": TRIALS, "seed": 1, "faults": [DRAINED],
                                      "fault_draw": "sequential", "conditions": CONDITIONS}))
    out = tmp_path / "out"
    result = processes.run(["ros2", "run", "c130_bringup", "campaign", "--config", str(config),
                            "--out", str(out), "--jobs", "2"], 1200)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    for condition in load_campaign(config).conditions:
        record = json.loads((out / condition.name / "condition.json").read_text())
        assert [t["trial"] for t in record["trials"]] == list(range(TRIALS)), condition.name
        assert {t["outcome"] for t in record["trials"]} == {"completed"}, condition.name
        assert record["reruns"] == [] and record["restarts"] == {}, condition.name
        bag = Bag(out / condition.name / "bag")
        trials = recorded_trials(bag)
        assert [t.number for t in trials] == list(range(TRIALS)), condition.name
        assert Counter((t.attempts, t.ended_count) for t in trials) == {(1, 1): TRIALS}, \
            condition.name
        assert all(len(t.true_levels) == 2 and t.diagnoses for t in trials), condition.name
        assert all(t.ended["outcome"] == "completed" for t in trials), condition.name
        counts = Counter(m.topic for m in bag.raw_messages(
            [protocol.LEAK, protocol.DIAGNOSIS, protocol.TRIAL_EVENTS]))
        assert counts == {protocol.LEAK: TRIALS, protocol.DIAGNOSIS: TRIALS,
                          protocol.TRIAL_EVENTS: 2 * TRIALS}, condition.name
