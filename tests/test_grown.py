"""More trials without starting over: a campaign whose `trials` grew runs the new trials
only (trials are independent given their seeds), keeps the ones it has, and its results
are those of a fresh run of as many trials, through either transport; any other change
still runs the condition again from scratch."""
from __future__ import annotations

import csv
import json

import pytest
import yaml

from c130_bringup.graph import processes

#: What trials.csv says of a trial that the wall clock does not.
WALL_CLOCK = ("mean_decision_ms", "mean_response_ms", "max_response_ms", "diagnosis_ms")
CONDITIONS = [{"controller": "mpc", "noise": 0.02}, {"controller": "online_rl"},
              {"controller": "all_open", "noise": 0.05, "noise_mode": "process"}]


def write_config(path, trials, conditions=CONDITIONS):
    path.write_text(yaml.safe_dump({"trials": trials, "seed": 11, "faults": [0, 1, 2, 3, 4],
                                    "fault_draw": "random", "conditions": conditions}))
    return path


def campaign(config, out, transport):
    result = processes.run(["ros2", "run", "c130_bringup", "campaign", "--config", str(config),
                            "--out", str(out), "--jobs", "2", "--transport", transport], 900)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    evaluated = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)], 300)
    assert evaluated.returncode == 0, evaluated.stderr
    return result


def rows(out):
    with open(out / "trials.csv") as table:
        return [{k: v for k, v in row.items() if k not in WALL_CLOCK}
                for row in csv.DictReader(table)]


@pytest.mark.parametrize(("transport", "before", "after"), [("in-process", 4, 6), ("dds", 2, 3)])
def test_grown_trials_run_the_new_ones_only_and_equal_a_fresh_run(tmp_path, transport,
                                                                   before, after):
    grown, fresh = tmp_path / "grown", tmp_path / "fresh"
    campaign(write_config(tmp_path / "before.yaml", before), grown, transport)
    kept_bags = {path: path.stat().st_size for path in grown.glob("*/bag/*.mcap")}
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
    # the kept trials' bags were written again under the new identity, not run again
    assert {path.parent.parent.name for path in kept_bags} == \
        {p.parent.parent.name for p in grown.glob("*/bag/*.mcap")}


def test_fewer_trials_or_any_other_change_runs_a_condition_again(tmp_path):
    out = tmp_path / "out"
    campaign(write_config(tmp_path / "a.yaml", 3, CONDITIONS[:1]), out, "in-process")
    result = campaign(write_config(tmp_path / "b.yaml", 2, CONDITIONS[:1]), out, "in-process")
    assert "running again: changed since it ran: trials 3 -> 2" in result.stderr
    result = campaign(write_config(tmp_path / "c.yaml", 4, [{**CONDITIONS[0], "noise": 0.03}]),
                      out, "in-process")
    assert "kept from before, " not in result.stderr
