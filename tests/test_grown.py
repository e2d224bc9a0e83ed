"""More trials without starting over: a campaign whose `trials` grew runs the new trials
only (trials are independent given their seeds), keeps the ones it has, and its results
are those of a fresh run of as many trials, through either transport; any other change
still runs the condition again from scratch."""
from __future__ import annotations

import json
import shutil

import pytest
import yaml

from graph_helpers import campaign_and_evaluate as campaign, evaluated_rows as rows

CONDITIONS = [{"controller": "mpc", "noise": 0.02}, {"controller": "online_rl"},
              {"controller": "all_open", "noise": 0.05, "noise_mode": "process"}]


def write_config(path, trials, conditions=CONDITIONS):
    path.write_text(yaml.safe_dump({"trials": trials, "seed": 11, "faults": [0, 1, 2, 3, 4],
                                    "fault_draw": "random", "conditions": conditions}))
    return path


@pytest.mark.parametrize(("transport", "before", "after"), [("in-process", 4, 6), ("dds", 2, 3)])
def test_grown_trials_run_the_new_ones_only_and_equal_a_fresh_run(tmp_path, transport,
                                                                   before, after):
    grown, fresh = tmp_path / "grown", tmp_path / "fresh"
    campaign(write_config(tmp_path / "before.yaml", before), grown, transport)
    ran = rows(grown, wall_clock=True)
    result = campaign(write_config(tmp_path / "after.yaml", after), grown, transport)
    campaign(write_config(tmp_path / "fresh.yaml", after), fresh, transport)
    n = len(CONDITIONS)
    assert f"{n * before} kept from before" in result.stderr
    assert result.stderr.count(f"{before} trials kept from before, {after - before} to run "
                               f"(trials {before} -> {after})") == n
    assert rows(grown) == rows(fresh)  # trial for trial, to the last bit
    for condition in json.loads((grown / "campaign.json").read_text())["conditions"]:
        directory = grown / condition["condition"]
        record = json.loads((directory / "condition.json").read_text())
        assert [t["trial"] for t in record["trials"]] == list(range(after))
        assert sorted(p.name for p in directory.glob("bag*")) == ["bag", f"bag_from{before}"]
    # the kept trials were not run again: their decision and response times, which no
    # two runs share, are those of the first run (their bags written again as they were)
    assert [row for row in rows(grown, wall_clock=True) if int(row["trial"]) < before] == ran


def test_grown_twice_past_ten_trials_equals_a_fresh_run_in_trial_order(tmp_path):
    """4 -> 10 -> 12: the bags bag, bag_from4 and bag_from10 read in the order of their
    trials (by name, 10 and 11 came before 4 to 9 and the summary's means differed from
    a fresh run's in the last bits)."""
    grown, fresh, conditions = tmp_path / "grown", tmp_path / "fresh", CONDITIONS[::2]
    for trials in (4, 10, 12):
        campaign(write_config(tmp_path / f"{trials}.yaml", trials, conditions), grown,
                 "in-process")
    campaign(write_config(tmp_path / "fresh.yaml", 12, conditions), fresh, "in-process")
    assert [int(row["trial"]) for row in rows(grown)] == [*range(12)] * len(conditions)
    assert rows(grown) == rows(fresh)
    assert rows(grown, "summary.csv") == rows(fresh, "summary.csv")


def test_a_growth_whose_process_was_killed_runs_its_new_trials_again(tmp_path):
    """Killed while it ran trials 2 on, a growth leaves their bag beside condition.json
    of the 2 trials (here a copy of the first bag stands for it): the next growth runs
    them again into a bag of its own (it stopped on the bag it found there)."""
    grown, fresh, conditions = tmp_path / "grown", tmp_path / "fresh", CONDITIONS[2:]
    campaign(write_config(tmp_path / "2.yaml", 2, conditions), grown, "in-process")
    (directory,) = [p for p in grown.iterdir() if (p / "condition.json").exists()]
    shutil.copytree(directory / "bag", directory / "bag_from2")
    campaign(write_config(tmp_path / "3.yaml", 3, conditions), grown, "in-process")
    campaign(write_config(tmp_path / "fresh.yaml", 3, conditions), fresh, "in-process")
    assert rows(grown) == rows(fresh)


def test_fewer_trials_or_any_other_change_runs_a_condition_again(tmp_path):
    out = tmp_path / "out"
    campaign(write_config(tmp_path / "a.yaml", 3, CONDITIONS[:1]), out, "in-process")
    result = campaign(write_config(tmp_path / "b.yaml", 2, CONDITIONS[:1]), out, "in-process")
    assert "running again: changed since it ran: trials 3 -> 2" in result.stderr
    result = campaign(write_config(tmp_path / "c.yaml", 4, [{**CONDITIONS[0], "noise": 0.03}]),
                      out, "in-process")
    assert "kept from before, " not in result.stderr
