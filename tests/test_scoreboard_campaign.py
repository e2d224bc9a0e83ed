"""End to end: a short campaign (one fault of each family, MPC told by the oracle and by
our diagnoser, all_open) run in-process and evaluated, whose scoreboard.csv is traced
row by row to its trials.csv: every number a mean or a share of trials.csv's columns over
the row's trials, the ratios over the limit that best_achievable finds for them, the
comparisons paired over the same trials."""
from __future__ import annotations

import csv

import numpy as np
import pytest
import yaml

from c130_bringup.analysis.limits import searched
from c130_bringup.graph import processes
from c130_fuel_sim import metrics

#: The campaign's scenarios and the family each is in, said by hand.
FAMILIES = {"none": "no fault", "leak T2": "leaks", "pump_failure T1": "pumps",
            "valve_stuck_closed V1": "valves", "sensor_bias T3 b=-5": "sensors",
            "leak T2 + sensor_stuck T1": "double faults"}
CONDITIONS = [{"controller": "mpc", "noise": 0.02},
              {"controller": "mpc", "noise": 0.02, "diagnosis": "diagnoser"},
              {"controller": "all_open", "noise": 0.02}]
PROGNOSIS = {"prognosis_ra": "prognosis_ra", "prognostic_horizon": "prognostic_horizon",
             "alpha_lambda_10_rate": "alpha_lambda_10", "alpha_lambda_20_rate": "alpha_lambda_20"}


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory):
    """(scoreboard.csv's rows, trials.csv's rows, report.md) of the campaign: 12 trials a
    condition, each scenario twice."""
    out = tmp_path_factory.mktemp("scoreboard")
    config = out.parent / f"{out.name}.yaml"
    config.write_text(yaml.safe_dump({"trials": 12, "seed": 7, "fault_draw": "sequential",
                                      "faults": list(FAMILIES), "conditions": CONDITIONS}))
    ran = processes.run(["ros2", "run", "c130_bringup", "campaign", "--config", str(config),
                         "--out", str(out), "--jobs", "2", "--transport", "in-process"], 600)
    assert ran.returncode == 0, ran.stdout + ran.stderr
    done = processes.run(["ros2", "run", "c130_bringup", "evaluate", "--jobs", "2", str(out)],
                         600)
    assert done.returncode == 0, done.stdout + done.stderr
    return (list(csv.DictReader(open(out / "scoreboard.csv"))),
            list(csv.DictReader(open(out / "trials.csv"))), (out / "report.md").read_text())


def numbers(rows, column):
    return [float(r[column]) for r in rows if r.get(column, "") not in ("", "nan")]


def assert_mean(row, score, values):
    """``score``'s mean and interval in ``row``, as Student's t gives them over
    ``values`` ('' where there are none, the bounds '' for one)."""
    if not values:
        assert (row[score], row[f"{score}_low"], row[f"{score}_high"]) == ("", "", ""), score
        return
    mean, low, high = metrics.mean_ci95(values)
    assert float(row[score]) == pytest.approx(mean, rel=1e-12), score
    if len(values) > 1:
        assert (float(row[f"{score}_low"]), float(row[f"{score}_high"])) == \
            pytest.approx((low, high), rel=1e-9, abs=1e-12), score


def assert_share(row, score, hits):
    if not hits:
        assert row[score] == "", score
        return
    share, low, high = metrics.share_ci95(hits)
    assert (float(row[score]), float(row[f"{score}_low"]), float(row[f"{score}_high"])) == \
        pytest.approx((share, low, high)), score


def test_every_scoreboard_row_is_its_trials_in_trials_csv(evaluated):
    board, trials, _ = evaluated
    names = list(dict.fromkeys(t["condition"] for t in trials))
    assert [(r["condition"], r["family"]) for r in board] == \
        [(name, family) for name in names for family in FAMILIES.values()]
    limits = {fault: searched((fault, 1.0, 1.0))[0] for fault in FAMILIES}  # the paper's time
    for row in board:
        mine = [t for t in trials if t["condition"] == row["condition"]
                and FAMILIES[t["fault"]] == row["family"]]
        counted = [t for t in mine if not t["excluded"]]
        assert (int(row["trials"]), int(row["left_out"])) == (len(counted), len(mine) - len(counted))
        assert len(counted) == 2
        for metric in ("max_imbalance", "total_imbalance", "stranded_fuel", "mean_decision_ms",
                       "mean_response_ms", "diagnosis_ms", "prognosis_ms"):
            assert_mean(row, metric, numbers(counted, metric))
        for metric in ("max_imbalance", "total_imbalance"):
            limit = np.mean([getattr(limits[t["fault"]], metric) for t in counted])
            assert float(row[f"limit_{metric}"]) == pytest.approx(limit)
            if limit > 0:
                assert float(row[f"{metric}_ratio"]) == pytest.approx(float(row[metric]) / limit)
            else:
                assert row[f"{metric}_ratio"] == ""
        faulty = row["family"] != "no fault"
        assert_share(row, "detection_rate", [1 - m for m in numbers(counted, "missed")]
                     if faulty else [])
        assert_share(row, "false_alarm_rate", numbers(counted, "false_alarm"))
        assert_share(row, "isolation_rate", numbers(counted, "isolated"))
        assert_mean(row, "detection_delay_steps", numbers(
            [t for t in counted if t["false_alarm"] == "0"], "detection_delay_steps"))
        assert_mean(row, "isolation_delay_steps", numbers(
            [t for t in counted if t["isolated"] == "1"], "isolation_delay_steps"))
        assert_mean(row, "detection_fraction", numbers(
            [t for t in counted if t["false_alarm"] == "0"], "detection_fraction"))
        # a campaign with no prognoser: trials.csv has no prognosis, the scoreboard none;
        # one with it: the scoreboard's is trials.csv's
        for score, column in PROGNOSIS.items():
            (assert_share if score.endswith("_rate") else assert_mean)(
                row, score, numbers(counted, column))


def test_each_row_is_compared_with_the_lowest_of_its_family_over_the_same_trials(evaluated):
    board, trials, _ = evaluated
    for row in board:
        group = [r for r in board if r["family"] == row["family"]]
        lowest = min(group, key=lambda r: float(r["max_imbalance"]))
        assert row["compared_with"] == lowest["condition"]
        if row is lowest:
            assert row["max_imbalance_difference"] == ""
            continue
        pairs = [(float(a["max_imbalance"]), float(b["max_imbalance"])) for a in trials
                 for b in trials if a["condition"] == row["condition"]
                 and b["condition"] == lowest["condition"] and a["trial"] == b["trial"]
                 and FAMILIES[a["fault"]] == row["family"]]
        mean, low, high = metrics.paired_difference(*zip(*pairs))
        assert int(row["paired_trials"]) == len(pairs) == 2
        assert (float(row["max_imbalance_difference"]),
                float(row["max_imbalance_difference_low"]),
                float(row["max_imbalance_difference_high"])) == pytest.approx((mean, low, high))


def test_the_report_has_the_scoreboard_in_words(evaluated):
    _, _, report = evaluated
    section = report[report.index("## Scoreboard"):report.index("## Every condition")]
    assert "No trial of this campaign is in the family growing faults: no rows there." in section
    assert "| pumps | 0.02 | MPC | our diagnoser | 2 |" in section
    diagnosis = section[section.index("**Diagnosis**"):section.index("**Prognosis**")]
    assert "| oracle |" not in diagnosis
