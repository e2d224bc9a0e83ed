"""The prognoser in a campaign: the node through DDS predicts what the in-process core
predicts, a prognoser of the user's serves on the same contract, a bad parameter stops
the node naming it, and a campaign without a prognoser is the campaign it was."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import yaml

from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.experiment.conditions import Condition
from c130_bringup.experiment.config import ConfigError, load_campaign
from c130_bringup.experiment.identity import condition_identity
from c130_bringup.graph import processes

ROOT = Path(__file__).resolve().parents[1]
PROGNOSIS_COLUMNS = ("prognosis_ra", "alpha_lambda_10", "alpha_lambda_20",
                     "prognostic_horizon")


def campaign(config, out, transport):
    return processes.run(["ros2", "run", "c130_bringup", "campaign", "--config", str(config),
                          "--out", str(out), "--jobs", "1", "--transport", transport], 600)


def prognoses(out: Path) -> dict:
    """Every recorded prognosis by (condition without its index, trial), but the wall
    time each took."""
    return {(bag.parent.name.split("_", 1)[1], trial.number): trial.prognoses[:, :-1]
            for bag in sorted(out.glob("*/bag")) for trial in recorded_trials(Bag(bag))}


@pytest.mark.parametrize("parameter,named", [
    ("members:=0", "parameter 'members'"), ("controller:=nosuch", "parameter 'controller'"),
    ("controller_parameters:='{horizon: 0}'", "parameter 'controller_parameters'"),
    ("measurement_topic:=/fuel/true_levels", "parameter 'measurement_topic'")])
def test_a_bad_parameter_stops_the_prognoser_naming_it(parameter, named):
    result = processes.run(["ros2", "run", "c130_ftc_controllers", "prognoser", "--ros-args",
                            "-p", parameter], 60)
    assert result.returncode == 2 and named in result.stderr, result.stderr


def test_the_prognoser_through_dds_equals_its_in_process_twin(tmp_path):
    """Two short trials each, a leak and a pump that fails over a ramp: a prognoser of the
    user's (the tutorial's, through the graph only), then ours told by the oracle, then by
    the diagnoser through the estimator (one graph serves them in this order: ours follows
    other measurements in the last)."""
    tutorial = ROOT / "examples" / "tutorial_prognoser.py"
    conditions = [{"controller": "mpc", "prognoser_command": f"python3 {tutorial}"},
                  {"controller": "mpc", "noise": 0.02, "prognoser": "ours"},
                  {"controller": "mpc", "noise": 0.02, "estimator": "kalman",
                   "diagnosis": "diagnoser", "prognoser": "ours"}]
    found, rows = {}, {}
    for transport, planned in (("in-process", conditions[1:]), ("dds", conditions)):
        config = tmp_path / f"{transport}.yaml"
        config.write_text(yaml.safe_dump({
            "trials": 2, "seed": 2, "faults": ["leak T2", "pump_degraded T1 c=0 ramp=10"],
            "fault_draw": "sequential", "conditions": planned}))
        out = tmp_path / transport
        result = campaign(config, out, transport)
        assert result.returncode == 0, result.stdout + result.stderr
        evaluate = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)], 300)
        assert evaluate.returncode == 0, evaluate.stderr
        found[transport] = prognoses(out)
        rows[transport] = list(csv.DictReader(open(out / "trials.csv")))
    ours = {key: value for key, value in found["dds"].items() if "user" not in key[0]}
    assert ours.keys() == found["in-process"].keys() and len(ours) == 4
    for key, predicted in ours.items():
        assert len(predicted) > 20  # every measurement of the trial
        assert np.array_equal(predicted, found["in-process"][key], equal_nan=True), key
    # told by the oracle, every prognosis has the crossing of the pump that fails (and of
    # the leak F=8)
    told = [predicted for key, predicted in ours.items() if "diagnoser" not in key[0]]
    assert len(told) == 2 and all(not np.isnan(p[:, 5]).any() for p in told)
    users = [r for r in rows["dds"] if "user" in r["condition"]]
    mine = [r for r in rows["dds"] if "user" not in r["condition"]]
    assert [{k: r[k] for k in PROGNOSIS_COLUMNS} for r in mine] == \
        [{k: r[k] for k in PROGNOSIS_COLUMNS} for r in rows["in-process"]]
    assert all(float(r["alpha_lambda_10"]) in (0.0, 1.0) for r in mine)
    # what a prediction took (wall ms, so not equal between transports), ours by its own word
    assert all(float(r["prognosis_ms"]) > 0 for r in mine + rows["in-process"])
    assert len(users) == 2 and all(r["prognosis_ra"] != "" for r in users)
    # the user's, recomputed from the bag: the fall of the total over the last step
    # extrapolated to 5 (noiseless, a measurement a time unit: the levels it read are the
    # true levels of each step), no spread, no crossing
    (bag,) = [b for b in (tmp_path / "dds").glob("*/bag") if "user" in b.parent.name]
    for trial in recorded_trials(Bag(bag)):
        totals = [sum(levels.tolist()) for levels in trial.true_levels]
        expected = [np.nan] + [k + max(totals[k] - 5.0, 0.0) / (totals[k - 1] - totals[k])
                               if totals[k - 1] > totals[k] else np.nan
                               for k in range(1, len(totals))]
        assert len(trial.prognoses) == len(totals) > 20
        np.testing.assert_allclose(trial.prognoses[:, 1], expected, rtol=1e-12)
        assert np.isnan(trial.prognoses[:, [2, 4, 5, 6]]).all()


def test_a_campaign_without_a_prognoser_keeps_its_identity_and_columns_empty(tmp_path):
    """Its name and identity hold nothing of a prognoser, and both transports run it
    (the graph waits for no prognosis) with the prognosis columns empty."""
    plain = Condition(0, "mpc", noise=0.02)
    assert plain.name == "00_mpc_sigma0.02_sensor_rho1"
    identity = condition_identity(plain, 0, ["leak T1"], "random")
    assert "prognoser" not in identity and "prognoser" not in identity["nodes"]
    config = tmp_path / "plain.yaml"
    config.write_text(yaml.safe_dump({"trials": 1, "faults": ["leak T1"],
                                      "conditions": [{"controller": "mpc"}]}))
    rows = []
    for transport in ("in-process", "dds"):
        out = tmp_path / transport
        result = campaign(config, out, transport)
        assert result.returncode == 0, result.stdout + result.stderr
        assert processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)],
                             300).returncode == 0
        rows.append(next(csv.DictReader(open(out / "trials.csv"))))
    assert all(row[k] == "" for row in rows for k in PROGNOSIS_COLUMNS)
    assert rows[0]["total_imbalance"] == rows[1]["total_imbalance"]


@pytest.mark.parametrize("entry,said", [
    ({"controller": "mpc", "prognoser": "theirs"}, "prognoser: 'theirs' is not one of"),
    ({"command": "python3 x.py", "prognoser": "ours"}, "prognoser: ours predicts under"),
    ({"controller": "mpc", "prognoser": "ours", "prognoser_command": "python3 x.py"},
     "give prognoser or prognoser_command"),
    ({"controller": "mpc", "prognoser_command": ""}, "prognoser_command: must be")])
def test_a_campaign_refuses_a_prognoser_it_cannot_run_at_its_key(tmp_path, entry, said):
    config = tmp_path / "bad.yaml"
    config.write_text(yaml.safe_dump({"trials": 1, "conditions": [entry]}))
    with pytest.raises(ConfigError, match=said):
        load_campaign(config)
