"""The scoreboard on a small hand-made trials table: which family a scenario is in, each
row's numbers by hand (a family no trial is in, one whose trials were all left out, a
campaign without prognosis columns and one with them), and what its section says."""
import numpy as np
import pytest

from c130_bringup.analysis.labels import fault_family, growing
from c130_bringup.analysis.limits import Floor
from c130_bringup.analysis.report import scoreboard as report
from c130_bringup.analysis.results import EvaluatedCondition, TrialRecord
from c130_bringup.analysis.scoreboard import COLUMNS, scoreboard
from c130_bringup.experiment.conditions import Diagnosis
from c130_fuel_sim import faults, limit, metrics


@pytest.mark.parametrize("scenario, family", [
    ("none", "no fault"), ("leak T2", "leaks"), ("leak T2 F=4 onset=3", "leaks"),
    ("pump_failure T1", "pumps"), ("valve_stuck_open V1", "valves"),
    ("valve_degraded V2 k=0.5", "valves"), ("sensor_bias T3 b=-5", "sensors"),
    ("sensor_stuck T1", "sensors"), ("leak T2 + sensor_stuck T1", "double faults"),
    ("pump_failure T1 + valve_stuck_closed V1", "double faults"),
])
def test_every_scenario_falls_in_one_family(scenario, family):
    assert fault_family(scenario) == family


@pytest.mark.parametrize("scenario", [
    "leak T2 ramp=10", "pump_degraded T1 c=0 onset=4 ramp=10", "sensor_bias T3 b=-5 ramp=2.5",
    "valve_degraded V2 k=0.5 ramp=5 + valve_stuck_closed V1",
    "valve_stuck_closed V1 + leak T2 F=4 ramp=20"])
def test_a_fault_with_a_ramp_makes_a_growing_fault_whatever_else_the_scenario_holds(scenario):
    assert fault_family(scenario) == "growing faults"


def test_a_ramp_of_0_is_a_fault_that_strikes_at_once():
    assert not growing("leak T2 ramp=0") and not growing("leak T2 F=4 onset=3")


FAULTS = ("leak T2", "leak T3", "none", "pump_failure T1", "leak T2")
#: The limit of each scenario, made up: (max, total).
LIMITS = {"leak T2": (5.0, 50.0), "leak T3": (7.0, 70.0), "none": (0.0, 0.0),
          "pump_failure T1": (20.0, 400.0)}


class MadeUpFloor(Floor):
    def of(self, scenario: str, dt: float = 1.0, period: float = 1.0) -> limit.Limit:
        return limit.Limit(scenario, *LIMITS[scenario], ())


def told(trial: TrialRecord, said: str | None, step: int = 3) -> None:
    """The trial's diagnosis metrics: the oracle's truth (``said`` None) or ``said`` at
    ``step``."""
    truth = faults.parse(trial.fault)
    trial.diagnosis = metrics.diagnosis_metrics(
        truth, [(None, truth)] if said is None else [(-1, faults.parse("none")),
                                                    (step, faults.parse(said))])
    trial.diagnosis |= {"diagnosis_ms": "" if said is None else 0.5,
                        "diagnosis_evaluations": "", "malformed_diagnoses": 0}


def condition(name, kind, maxima, stranded=(1.0, 3.0, 0.0, 20.0, 0.0),
              decision_ms=(0.1, 0.3, 0.2, 0.2, 0.2), excluded=(), said=None, **fields):
    """Trial k ran ``FAULTS[k]`` with plant seed k and reached ``maxima[k]`` (its total
    ten times that); those in ``excluded`` were left out."""
    trials = []
    for k, fault in enumerate(FAULTS):
        trial = TrialRecord(name, kind, 0.0, "sensor", 1.0, "", k, k, fault, fault, 25,
                            maxima[k], 10 * maxima[k], stranded[k], 0, decision_ms[k], 1.0,
                            0.5, 0.9, "completed", {}, "left out" if k in excluded else "",
                            np.zeros(3), np.zeros(2, dtype=int))
        told(trial, None if said is None else said[k], 5 if k == 4 else 3)
        trials.append(trial)
    return EvaluatedCondition(name, kind, 0.0, "sensor", 1.0, "", "d", trials,
                              planned=len(trials), horizon=1 if kind == "mpc" else "", **fields)


def campaign() -> list[EvaluatedCondition]:
    """MPC told by the oracle (its fifth trial left out), all_open (refusing the pump
    failure) and MPC told by our diagnoser: right on trials 0 and 4 (at steps 3 and 5),
    the wrong tank on 1, a false alarm on the fault-free 2, the pump failure missed."""
    return [condition("00_mpc", "mpc", (10.0, 14.0, 2.0, 30.0, 99.0), excluded=(4,)),
            condition("01_all_open", "all_open", (20.0, 30.0, 4.0, 50.0, 50.0),
                      excluded=(3,)),
            condition("02_mpc_diagnoser", "mpc", (12.0, 20.0, 3.0, 40.0, 11.0),
                      said=("leak T2", "leak T1", "leak T1", "none", "leak T2"),
                      diagnosis=Diagnosis.DIAGNOSER)]


def rows(conditions):
    board = scoreboard([(c, {}) for c in conditions], MadeUpFloor())
    return board, {(r["condition"], r["family"]): r for r in (s.row() for s in board.scores)}


T1, T2 = 12.706, 4.303  # Student's t at 1 and 2 degrees of freedom


def test_a_rows_control_and_cost_by_hand():
    board, found = rows(campaign())
    assert board.families == ["no fault", "leaks", "pumps"]
    assert board.absent == ["valves", "sensors", "double faults", "growing faults"]
    assert list(found) == [(c, f) for c in ("00_mpc", "01_all_open", "02_mpc_diagnoser")
                           for f in ("no fault", "leaks", "pumps")]
    assert all(set(r) == set(COLUMNS) for r in found.values())
    leaks = found[("00_mpc", "leaks")]
    assert (leaks["controller"], leaks["diagnosis"], leaks["prognoser"]) == \
        ("MPC", "oracle", "none")
    assert (leaks["trials"], leaks["left_out"]) == (2, 1)
    # trials 0 and 1: maxima 10 and 14, sd 2 sqrt(2), its mean's 2; limits 5 and 7
    half = T1 * 2
    assert (leaks["max_imbalance"], leaks["max_imbalance_low"], leaks["max_imbalance_high"]) \
        == pytest.approx((12, 12 - half, 12 + half))
    assert (leaks["limit_max_imbalance"], leaks["limit_total_imbalance"]) == (6, 60)
    assert (leaks["max_imbalance_ratio"], leaks["max_imbalance_ratio_high"]) == \
        pytest.approx((2, (12 + half) / 6))
    assert (leaks["total_imbalance"], leaks["total_imbalance_ratio"]) == pytest.approx((120, 2))
    assert (leaks["stranded_fuel"], leaks["stranded_fuel_high"]) == pytest.approx((2, 2 + T1))
    assert (leaks["mean_decision_ms"], leaks["mean_decision_ms_low"]) == \
        pytest.approx((0.2, 0.2 - T1 * 0.1))
    assert leaks["mean_response_ms"] == 0.5 and leaks["diagnosis_ms"] == ""
    # the oracle's truth: detected at the onset, isolated, never a false alarm
    assert (leaks["detection_rate"], leaks["false_alarm_rate"], leaks["isolation_rate"]) \
        == (1, 0, 1)
    assert (leaks["detection_delay_steps"], leaks["isolation_delay_steps"],
            leaks["detection_fraction"]) == (0, 0, 1)
    # no prognosis columns in this campaign's trials: nothing measured
    assert all(leaks[f"{p}{end}"] == "" for p in ("alpha_lambda_10_rate", "alpha_lambda_20_rate",
                                                   "prognosis_ra", "prognostic_horizon")
               for end in ("", "_low", "_high"))
    # a pump failure: one trial, no interval; a fault-free trial: the limit is 0, no ratio
    pumps = found[("00_mpc", "pumps")]
    assert (pumps["max_imbalance"], pumps["max_imbalance_low"], pumps["max_imbalance_ratio"]) \
        == (30, "", 1.5)
    assert found[("00_mpc", "no fault")]["max_imbalance_ratio"] == ""
    # all_open's only pump failure was left out: a row, with nothing measured
    refused = found[("01_all_open", "pumps")]
    assert (refused["trials"], refused["left_out"], refused["max_imbalance"],
            refused["compared_with"]) == (0, 1, "", "")


def test_every_column_of_one_row_by_hand():
    """02_mpc_diagnoser on the leaks: trials 0, 1 and 4 (leak T2, leak T3, leak T2; limits
    5, 7, 5 and 50, 70, 50), all counted."""
    row = rows(campaign())[1][("02_mpc_diagnoser", "leaks")]
    # maxima 12, 20, 11: mean 43/3, variance ((-7/3)^2 + (17/3)^2 + (-10/3)^2) / 2 = 73/3
    mean, half = 43 / 3, T2 * np.sqrt(73 / 3 / 3)
    limit = 17 / 3
    # stranded 1, 3, 0: variance 7/3; decisions 0.1, 0.3, 0.2 ms: sd 0.1
    stranded, stranded_half = 4 / 3, T2 * np.sqrt(7 / 3 / 3)
    decision_half = T2 * 0.1 / np.sqrt(3)
    # detected at 3, 3, 5 (variance 4/3); isolated (the last diagnosis right) on 0 and 4,
    # at 3 and 5; Wilson at n = 3: 3 of 3 [0.4385, 1], 0 of 3 [0, 0.5615], 2 of 3
    # [0.2077, 0.9385]
    detection_half = T2 * np.sqrt(4 / 3 / 3)
    # against 00_mpc, the lowest (12): paired on trials 0 and 1 (its trial 4 left out),
    # 12 - 10 and 20 - 14
    expected = {
        "condition": "02_mpc_diagnoser", "controller": "MPC", "diagnosis": "our diagnoser",
        "prognoser": "none", "noise": 0.0, "noise_mode": "sensor", "family": "leaks",
        "trials": 3, "left_out": 0, "limit_max_imbalance": limit,
        "limit_total_imbalance": 10 * limit,
        "max_imbalance": mean, "max_imbalance_low": mean - half,
        "max_imbalance_high": mean + half,
        "max_imbalance_ratio": mean / limit, "max_imbalance_ratio_low": (mean - half) / limit,
        "max_imbalance_ratio_high": (mean + half) / limit,
        "total_imbalance": 10 * mean, "total_imbalance_low": 10 * (mean - half),
        "total_imbalance_high": 10 * (mean + half),
        "total_imbalance_ratio": mean / limit,
        "total_imbalance_ratio_low": (mean - half) / limit,
        "total_imbalance_ratio_high": (mean + half) / limit,
        "stranded_fuel": stranded, "stranded_fuel_low": stranded - stranded_half,
        "stranded_fuel_high": stranded + stranded_half,
        "detection_rate": 1, "detection_rate_low": 0.4385, "detection_rate_high": 1,
        "false_alarm_rate": 0, "false_alarm_rate_low": 0, "false_alarm_rate_high": 0.5615,
        "isolation_rate": 2 / 3, "isolation_rate_low": 0.2077, "isolation_rate_high": 0.9385,
        "detection_delay_steps": 11 / 3, "detection_delay_steps_low": 11 / 3 - detection_half,
        "detection_delay_steps_high": 11 / 3 + detection_half,
        "isolation_delay_steps": 4, "isolation_delay_steps_low": 4 - T1,
        "isolation_delay_steps_high": 4 + T1,
        # leaks that strike at once: whole when found, in every trial
        "detection_fraction": 1, "detection_fraction_low": 1, "detection_fraction_high": 1,
        **{f"{p}{end}": "" for p in ("alpha_lambda_10_rate", "alpha_lambda_20_rate",
                                     "prognosis_ra", "prognostic_horizon")
           for end in ("", "_low", "_high")},
        "mean_decision_ms": 0.2, "mean_decision_ms_low": 0.2 - decision_half,
        "mean_decision_ms_high": 0.2 + decision_half,
        "mean_response_ms": 0.5, "mean_response_ms_low": 0.5, "mean_response_ms_high": 0.5,
        "diagnosis_ms": 0.5, "diagnosis_ms_low": 0.5, "diagnosis_ms_high": 0.5,
        "prognosis_ms": "", "prognosis_ms_low": "", "prognosis_ms_high": "",
        "compared_with": "00_mpc", "max_imbalance_difference": 4,
        "max_imbalance_difference_low": 4 - T1 * 2, "max_imbalance_difference_high": 4 + T1 * 2,
        "paired_trials": 2}
    assert list(expected) == list(COLUMNS)
    for column, value in expected.items():
        if isinstance(value, str):
            assert row[column] == value, column
        else:
            assert row[column] == pytest.approx(value, abs=1e-4), column


def test_a_repeated_condition_is_a_row_once_by_its_first():
    again = condition("03_mpc_again", "mpc", (1.0, 1.0, 1.0, 1.0, 1.0))
    _, found = rows([*campaign(), again])
    assert {name for name, _ in found} == {"00_mpc", "01_all_open", "02_mpc_diagnoser"}


def test_a_prognoser_makes_a_row_of_its_own_named_by_who_predicted():
    """The same trials predicted by ours and by a user's: rows of their own, not repeats
    of the condition without a prognoser."""
    maxima = (10.0, 14.0, 2.0, 30.0, 99.0)
    ours = condition("03_mpc_prognoser", "mpc", maxima, excluded=(4,), prognoser="ours")
    yours = condition("04_mpc_userprognoser", "mpc", maxima, excluded=(4,), prognoser="user",
                      prognoser_command="python3 examples/my_prognoser.py")
    _, found = rows([*campaign(), ours, yours])
    assert [found[(name, "leaks")]["prognoser"] for name in
            ("00_mpc", "03_mpc_prognoser", "04_mpc_userprognoser")] == \
        ["none", "our prognoser", "prognoser my_prognoser.py"]


def test_each_row_against_the_lowest_of_its_family_paired_over_the_same_trials():
    _, found = rows(campaign())
    lowest = found[("00_mpc", "leaks")]
    assert (lowest["compared_with"], lowest["max_imbalance_difference"]) == ("00_mpc", "")
    # trials 0 and 1 pair (00_mpc left out trial 4): 20 - 10, 30 - 14; 12 - 10, 20 - 14
    for name, (mean, sd_of_mean) in (("01_all_open", (13, 3)), ("02_mpc_diagnoser", (4, 2))):
        row = found[(name, "leaks")]
        assert row["compared_with"] == "00_mpc" and row["paired_trials"] == 2
        assert (row["max_imbalance_difference"], row["max_imbalance_difference_low"],
                row["max_imbalance_difference_high"]) == pytest.approx(
            (mean, mean - T1 * sd_of_mean, mean + T1 * sd_of_mean))
    # one pair only (all_open's pump failure was left out): compared, no difference
    pumps = found[("02_mpc_diagnoser", "pumps")]
    assert (pumps["compared_with"], pumps["max_imbalance_difference"]) == ("00_mpc", "")


def test_a_diagnosers_rates_and_delays_by_the_dx_definitions_by_hand():
    _, found = rows(campaign())
    leaks = found[("02_mpc_diagnoser", "leaks")]
    # trials 0, 1, 4 detected at 3, 3, 5; the last diagnosis right on 0 and 4
    assert (leaks["detection_rate"], leaks["detection_rate_low"]) == \
        pytest.approx((1, 0.4385), abs=1e-4)
    assert (leaks["false_alarm_rate"], leaks["false_alarm_rate_high"]) == \
        pytest.approx((0, 0.5615), abs=1e-4)
    assert (leaks["isolation_rate"], leaks["isolation_rate_low"],
            leaks["isolation_rate_high"]) == pytest.approx((2 / 3, 0.2077, 0.9385), abs=1e-4)
    sd = np.std([3, 3, 5], ddof=1) / np.sqrt(3)
    assert (leaks["detection_delay_steps"], leaks["detection_delay_steps_high"]) == \
        pytest.approx((11 / 3, 11 / 3 + T2 * sd))
    assert (leaks["isolation_delay_steps"], leaks["isolation_delay_steps_low"]) == \
        pytest.approx((4, 4 - T1 * 1))
    assert (leaks["diagnosis_ms"], leaks["diagnosis"]) == (0.5, "our diagnoser")
    # a fault-free trial: nothing to detect, a false alarm, not isolated (it named a leak)
    clean = found[("02_mpc_diagnoser", "no fault")]
    assert (clean["detection_rate"], clean["false_alarm_rate"], clean["isolation_rate"],
            clean["detection_delay_steps"]) == ("", 1, 0, "")
    missed = found[("02_mpc_diagnoser", "pumps")]
    assert (missed["detection_rate"], missed["isolation_rate"],
            missed["detection_delay_steps"]) == (0, 0, "")


def with_prognosis(conditions):
    """00_mpc's first two trials with trials.csv's prognosis columns, as a prognoser's
    campaign has them: in the record's ``prognosis`` where it has one (issue 31's
    prognoser), else among the columns ``diagnosis`` adds to the row."""
    for trial, (ra, a10, a20, horizon) in zip(conditions[0].trials,
                                             ((0.9, 1, 1, 10.0), (0.7, 0, 1, 6.0))):
        getattr(trial, "prognosis", trial.diagnosis).update(
            {"prognosis_ra": ra, "alpha_lambda_10": a10, "alpha_lambda_20": a20,
             "prognostic_horizon": horizon})
    return conditions


def test_the_prognosis_columns_are_read_where_trials_have_them():
    _, found = rows(with_prognosis(campaign()))
    leaks = found[("00_mpc", "leaks")]
    assert (leaks["prognosis_ra"], leaks["prognosis_ra_low"]) == \
        pytest.approx((0.8, 0.8 - T1 * 0.1))
    assert (leaks["alpha_lambda_10_rate"], leaks["alpha_lambda_10_rate_low"]) == \
        pytest.approx((0.5, 0.0945), abs=1e-4)
    assert leaks["alpha_lambda_20_rate"] == 1
    assert (leaks["prognostic_horizon"], leaks["prognostic_horizon_high"]) == \
        pytest.approx((8, 8 + T1 * 2))
    assert found[("02_mpc_diagnoser", "leaks")]["prognosis_ra"] == ""


def test_the_section_says_in_words_what_each_table_holds():
    text = "\n".join(report.section(rows(campaign())[0]))
    assert "No trial of this campaign is in the families valves, sensors, double faults, " \
           "growing faults: no rows there." in text
    assert "| leaks | 0 | MPC | oracle | 2 (1 left out) | 12.0 [0*, 37.4] | 2.00 [0*, 6.24] " \
           "| 120.0 [0*, 374.1] | 2.00 [0*, 6.24] | 2.0 [0*, 14.7] | 0.200 [0*, 1.471] " \
           "| lowest |" in text
    assert "| leaks | 0 | all_open | oracle | 3 | 33.3" in text
    assert "| +13.0 [-25.1, +51.1] |" in text
    assert "| pumps | 0 | all_open | oracle | 0 (1 left out) | - | - | - | - | - | - | - |" in text
    assert "| pumps | 0 | MPC | our diagnoser | 1 | 40.0 | 2.00 |" in text
    assert "fewer than 2 paired trials" in text
    # the diagnosis table: the conditions the oracle did not tell the truth alone
    diagnosis = text[text.index("**Diagnosis**"):text.index("**Prognosis**")]
    assert "| oracle |" not in diagnosis
    assert "| leaks | 0 | MPC | our diagnoser | 3 | 100% [44%, 100%] | 0% [0%, 56%] | " \
           "67% [21%, 94%] | 3.7 [0.8, 6.5] | 4.0 [0*, 16.7] | 1.00 [1.00, 1.00] | " \
           "0.500 [0.500, 0.500] |" \
        in diagnosis
    assert "no trial of this campaign has one" in text
    assert report.CUT in text


def test_the_section_tables_prognosis_where_it_was_measured_and_only_there():
    text = "\n".join(report.section(rows(with_prognosis(campaign()))[0]))
    prognosis = text[text.index("**Prognosis**"):]
    assert "| leaks | 0 | MPC | oracle | none | 2 (1 left out) | 50% [9%, 91%] | " \
           "100% [34%, 100%] | 0.80 [-0.47, 2.07] | 8.0 [0*, 33.4] |" in prognosis
    assert "our diagnoser" not in prognosis
