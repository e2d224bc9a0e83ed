"""The report of a campaign of a user's own, through DDS, says only what is so: a
diagnoser of theirs (examples/tutorial_diagnoser.py), a controller node of theirs
(examples/tutorial_all_open.py) and a condition changed between two runs into one
directory (MPC's horizon 2, then 3), each in the report as what it is."""
from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from c130_bringup.graph import processes

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FAULT = "leak T2 F=4"   # beyond the paper's leaks: the faults section and its true diagnosis
CONDITIONS = [
    # the user's diagnoser first, as the campaign had it: a first condition of
    # an arm was taken for its "true diagnosis" column
    {"controller": "mpc", "noise": 0.02, "diagnosis": "diagnoser",
     "diagnoser_command": f"{sys.executable} {EXAMPLES / 'tutorial_diagnoser.py'}"},
    {"controller": "mpc", "noise": 0.02, "diagnosis": "diagnoser"},
    {"controller": "mpc", "noise": 0.02},
    {"command": f"{sys.executable} {EXAMPLES / 'tutorial_all_open.py'}",
     "label": "tutorial_all_open", "noise": 0.02},
]


def run(config: Path, out: Path) -> None:
    result = processes.run(["ros2", "run", "c130_bringup", "campaign", "--config", str(config),
                            "--out", str(out), "--jobs", "2"], 600)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """The campaign run with horizon 2, then with horizon 3 into the same directory, and
    evaluated: (its directory, report.md, trials.csv's rows, evaluate's stderr)."""
    out = tmp_path_factory.mktemp("users")
    config = out.parent / f"{out.name}.yaml"
    for horizon in (2, 3):
        config.write_text(yaml.safe_dump({
            "trials": 2, "seed": 2018, "fault_draw": "sequential", "faults": [FAULT, "none"],
            "conditions": [*CONDITIONS, {"controller": "mpc", "noise": 0.02,
                                         "horizon": horizon}]}))
        run(config, out)
    result = processes.run(["ros2", "run", "c130_bringup", "evaluate", "--jobs", "2",
                            str(out)], 600)
    assert result.returncode == 0, result.stdout + result.stderr
    return (out, (out / "report.md").read_text(),
            list(csv.DictReader(open(out / "trials.csv"))), result.stderr)


def section(text: str, heading: str) -> str:
    start = text.index(heading)
    end = text.find("\n## ", start + 1)
    return text[start:end if end > 0 else len(text)]


def test_the_report_holds_what_the_campaign_plans_and_names_the_leftover(campaign):
    out, text, rows, stderr = campaign
    old = "04_mpc_sigma0.02_sensor_rho1_horizon2"
    assert (out / old).is_dir()  # the earlier run's, still there
    assert "Every condition campaign.json plans (5) is here with all its trials." in text
    assert (f"Left out: 1 condition directory campaign.json no longer plans (an earlier "
            f"config's), `{old}`; `rm -r {out / old}` removes it.") in text
    assert old in stderr
    assert "MPC N=3" in text and "MPC N=2" not in text
    assert {r["condition"] for r in rows} == {
        "00_mpc_sigma0.02_sensor_rho1_userdiagnoser", "01_mpc_sigma0.02_sensor_rho1_diagnoser",
        "02_mpc_sigma0.02_sensor_rho1", "03_tutorial_all_open_sigma0.02_sensor_rho1",
        "04_mpc_sigma0.02_sensor_rho1_horizon3"}
    assert "**Small samples.**" in text


def test_the_true_diagnosis_is_the_oracles_and_each_diagnoser_has_rows_of_its_own(campaign):
    _, text, rows, _ = campaign
    faults = section(text, "## Faults beyond leaks")
    assert 'The fault classes of this campaign (model.md, "Faults beyond leaks"): leak F=4, ' \
        "none;" in faults
    assert "| fault class | MPC | MPC N=3 | tutorial_all_open |" in faults
    oracle = [float(r["max_imbalance"]) for r in rows if r["condition"] ==
              "02_mpc_sigma0.02_sensor_rho1" and r["fault"] == FAULT and not r["excluded"]]
    cell = f"{np.mean(oracle):.1f} (" if oracle else "no trial counted"
    assert f"| leak F=4 | {cell}" in faults
    diagnosis = section(text, "## Diagnosis")
    for diagnoser in ("diagnoser tutorial_diagnoser.py", "our diagnoser"):
        assert f"| {diagnoser} | leak | 0.02 | 1 |" in diagnosis
        assert f"| MPC | {diagnoser} | 0.02 |" in diagnosis
    assert "diagnoser tutorial_diagnoser.py reports none; our diagnoser's, " in diagnosis


def test_a_users_node_has_the_policy_the_plant_applied_and_the_plants_cost(campaign):
    _, text, rows, _ = campaign
    node = "03_tutorial_all_open_sigma0.02_sensor_rho1"
    steps = sum(int(r["steps"]) for r in rows if r["condition"] == node and not r["excluded"])
    assert (f"| tutorial_all_open *(applied)* | {steps} | 1 | 111111 (100%) |"
            in section(text, "## What policy"))
    trials = section(text, "## A representative trial")
    assert "(for a node of yours, those the plant applied)" in trials
    row = next(line for line in text.splitlines() if line.startswith(f"| {node} |"))
    assert "*(response)* | - |" in row
