"""Evaluation without a graph: why a trial is left out, what a summary counts, that the
CSVs read back to the very doubles that were computed, and what the report says."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from c130_bringup.analysis import trade_off
from c130_bringup.analysis.comparisons import paired
from c130_bringup.analysis.evaluation import evaluation
from c130_bringup.analysis.reading import (
    EvaluationError,
    _diagnosis_of,
    exclusion,
    read_campaign,
)
from c130_bringup.analysis.report import document, figures, tables
from c130_bringup.analysis.results import EvaluatedCondition, TrialRecord
from c130_bringup.analysis.summary import summarize, write_csv
from c130_bringup.bags.trials import RecordedTrial
from c130_bringup.experiment.conditions import Diagnosis
from c130_fuel_sim import faults, metrics


def recorded(steps=3, outcome="completed", missed=0, levels=None, ended_count=1, errors=(),
             contested=""):
    fields = {"trial": "0", "seed": "1", "fault": "2", "steps": str(steps),
              "missed_deadlines": str(missed), "outcome": outcome, "contested": contested}
    levels = np.zeros((steps + 1, 6)) if levels is None else levels
    return RecordedTrial(0, fields, fields if outcome else None, ended_count,
                         np.arange(len(levels)), levels, np.zeros((max(len(levels) - 1, 0), 3)),
                         list(errors))


@pytest.mark.parametrize("trial, graph_reason, expected", [
    (recorded(), "", ("completed", "")),
    (recorded(outcome=None), "", ("no_end_event", "no end event in the bag")),
    (recorded(outcome="aborted"), "", ("aborted", "aborted")),
    (recorded(missed=2), "", ("completed", "missed deadlines")),
    (recorded(levels=np.zeros((2, 6))), "", ("completed", "incomplete record")),
    (recorded(ended_count=2), "", ("completed", "ended 2 times")),
    (recorded(missed=1), "controller died", ("completed", "controller died; missed deadlines")),
    (recorded(outcome=None, errors=["dt 0.5 differs"]), "",
     ("no_end_event", "controller refused: dt 0.5 differs; no end event in the bag")),
    (recorded(contested="2 writers matched on /fuel/valve_cmd"), "",
     ("completed", "contested: 2 writers matched on /fuel/valve_cmd")),
])
def test_every_reason_a_trial_is_left_out(trial, graph_reason, expected):
    assert exclusion(trial, graph_reason) == expected


def trial(number, max_imbalance, excluded=""):
    return TrialRecord("c", "mpc", 0.0, "sensor", 1.0, "", number, number, "leak T1", "leak T1",
                 25, max_imbalance, 10 * max_imbalance, 1.0, 0, 0.1, 64.0, 0.5, 0.9,
                 "completed", {}, excluded, np.zeros(3), np.zeros(2, dtype=int))


def test_a_summary_counts_and_names_what_it_leaves_out():
    condition = EvaluatedCondition("c", "mpc", 0.0, "sensor", 1.0, "", "digest", [
        trial(0, 10.0), trial(1, 20.0), trial(2, 99.0, "missed deadlines"),
        trial(3, 98.0, "aborted"), trial(4, 97.0, "missed deadlines")], planned=6)
    row = summarize(condition)
    assert (row["planned"], row["trials"], row["excluded"]) == (6, 2, 3)
    assert row["excluded_reasons"] == "aborted: 1; missed deadlines: 2"
    assert row["max_imbalance_mean"] == 15.0
    assert condition.shortfall() == "5 of 6 planned trials recorded"


def test_csv_floats_read_back_to_the_same_double(tmp_path):
    values = [0.1 + 0.2, 1 / 3, 2.0 ** -40, 123456.78901234567, float(np.float64(np.pi))]
    write_csv(tmp_path / "x.csv", ["v"], [{"v": v} for v in values])
    read = [float(row["v"]) for row in csv.DictReader(open(tmp_path / "x.csv"))]
    assert read == values


def written(directory, conditions) -> str:
    """The report of ``conditions``, as evaluate writes it."""
    return document.write(evaluation(directory, conditions, [summarize(c) for c in conditions])
                        ).read_text()


def test_the_report_lists_missing_conditions_first_and_the_reasons_of_exclusions(tmp_path):
    complete = EvaluatedCondition("00_mpc", "mpc", 0.0, "sensor", 1.0, "", "d", [
        trial(0, 10.0), trial(1, 12.0, "missed deadlines")], planned=2)
    missing = EvaluatedCondition("01_all_open", "all_open", 0.0, "sensor", 1.0, "", "d", [],
                        planned=2, status="missing: no bag")
    numbers = evaluation(tmp_path, [complete, missing], [summarize(complete), summarize(missing)])
    text = document.write(numbers).read_text()
    assert numbers.shortfalls == [("01_all_open", "missing: no bag; 0 of 2 planned "
                                   "trials recorded")]
    assert text.index("Missing or incomplete: 1 of 2") < text.index("## Every condition")
    assert "| 00_mpc | 1 | 1 (missed deadlines: 1, on leak) |" in text
    assert "| 0.100 | 64.0 | 0.50, 0.90 |" in text


def test_the_report_draws_a_noise_and_a_density_sweep(tmp_path):
    def condition(index, kind, noise, density, epsilon=""):
        trials = [trial(k, 10.0 + k + noise * 100) for k in range(3)]
        for t in trials:
            t.controller, t.fault = kind, "leak T1"
        return EvaluatedCondition(f"{index:02d}_{kind}", kind, noise, "sensor", density, epsilon, "d",
                         trials, planned=3)
    conditions = [condition(0, "all_open", 0.0, 1.0), condition(1, "all_open", 0.05, 1.0),
                  condition(2, "mpc", 0.0, 1.0), condition(3, "mpc", 0.0, 0.5)]
    text = written(tmp_path, conditions)
    assert (tmp_path / "fig_noise.png").stat().st_size > 0
    assert (tmp_path / "fig_density.png").stat().st_size > 0
    assert "## Sensor noise (the paper's Figure 1)" in text
    # trials 10, 11, 12: mean 11, sample sd 1; the 95% interval is 11 -+ t(2) 1 / sqrt(3)
    # with t(2) = 4.303 (Student's t, two trials' freedom): 11 -+ 2.48 = [8.5, 13.5]
    assert "| all_open | 11.0 [8.5, 13.5] | 16.0 [13.5, 18.5] |" in text
    assert "## Sampling density (the paper's Figure 2)" in text and "rho = 0.5" in text


def test_the_noise_sweep_shows_the_limit_and_how_close_each_controller_comes(tmp_path):
    def condition(index, kind, noise, max_imbalance):
        trials = [trial(k, max_imbalance) for k in range(2)]
        for t in trials:
            # a TLA leak: the limit is 5.0 (derived in test_limit's
            # test_the_limit_of_a_left_auxiliary_leak_is_5_by_hand)
            t.controller, t.fault = kind, "leak TLA"
        return EvaluatedCondition(f"{index:02d}_{kind}", kind, noise, "sensor", 1.0, "", "d", trials,
                         planned=2)
    conditions = [condition(0, "mpc", 0.0, 5.0), condition(1, "mpc", 0.1, 10.0)]
    text = written(tmp_path, conditions)
    assert "**How close to the limit: maximum imbalance**" in text
    assert "| MPC | 1.00 | 2.00 |" in text


def test_a_campaign_beyond_the_paper_gets_its_section_and_a_plain_answer(tmp_path):
    def condition(index, kind, noise, max_imbalance, estimator="none", delay=0):
        trials = [trial(k, max_imbalance) for k in range(2)]
        for t in trials:
            t.controller, t.fault = kind, "leak TLA"
        return EvaluatedCondition(f"{index:02d}_{kind}", kind, noise, "sensor", 1.0, "", "d", trials,
                         planned=2, estimator=estimator, detection_delay=delay)
    conditions = [condition(0, "mpc", 0.0, 5.0), condition(1, "mpc", 0.1, 20.0),
                  condition(2, "mpc", 0.0, 5.0, "kalman"),
                  condition(3, "mpc", 0.1, 6.0, "kalman"),
                  condition(4, "neural_rl", 0.0, 6.0), condition(5, "neural_rl", 0.1, 12.0),
                  condition(6, "mpc", 0.0, 9.0, delay=5)]
    text = written(tmp_path, conditions)
    assert text.index("## Beyond the paper") < text.index("## Sensor noise (the paper's Figure 1)")
    assert "| MPC + estimator | 5.0 [5.0, 5.0] | 6.0 [6.0, 6.0] |" in text
    assert "| MPC | 5.0 [5.0, 5.0] | 9.0 [9.0, 9.0] |" in text   # timely, then delay 5
    assert ("**Answer.** At sigma = 0.1 the lowest mean is MPC + estimator's (6.0, the limit "
            "being 5.0), below neural RL's; on raw measurements the learning controller (neural "
            "RL) is more robust than MPC: ") in text
    assert "a model-based controller with the filter a control engineer would add is the " \
        "most robust of all here." in text
    # every trial of a condition alike: the differences are exact, not estimated
    assert ("| the lowest against the next: MPC + estimator - neural RL | -6.0 | "
            "deterministic: 2 identical trials | lower |") in text
    assert ("| learning against model-based, on raw measurements: neural RL - MPC | -8.0 | "
            "deterministic: 2 identical trials | lower |") in text
    assert ("| what the estimator gives MPC: MPC + estimator - MPC | -14.0 | deterministic: 2 "
            "identical trials | lower |") in text
    assert (tmp_path / "fig_beyond_noise.png").stat().st_size > 0


def sweep_of(values: dict) -> list[EvaluatedCondition]:
    """Conditions of (kind, estimator, sigma) -> their trials' maximum imbalances, trial k
    of each the same fault and plant seed (a campaign's common random numbers)."""
    conditions = []
    for index, ((kind, estimator, noise), maxima) in enumerate(values.items()):
        trials = [trial(k, value) for k, value in enumerate(maxima)]
        for t in trials:
            t.controller, t.fault = kind, "leak TLA"
        conditions.append(EvaluatedCondition(f"{index:02d}_{kind}", kind, noise, "sensor", 1.0, "",
                                    "d", trials, planned=len(trials), estimator=estimator))
    return conditions


def test_the_plain_answer_finds_no_difference_where_the_paired_interval_holds_0(tmp_path):
    # neural RL's mean is lower at sigma 0.1, but trial by trial it is as often above MPC
    # as below: the paired differences -4, +3, -4, +3 (mean -0.5, sd sqrt(49/3), t(3) =
    # 3.182: -0.5 +- 6.43) hold 0 in their interval
    conditions = sweep_of({("mpc", "none", 0.0): [5, 5, 5, 5],
                           ("mpc", "none", 0.1): [20, 10, 20, 10],
                           ("neural_rl", "none", 0.0): [6, 6, 6, 6],
                           ("neural_rl", "none", 0.1): [16, 13, 16, 13]})
    text = written(tmp_path, conditions)
    assert ("| learning against model-based, on raw measurements: neural RL - MPC | -0.5 | "
            "[-6.9, +5.9], 4 paired trials | no difference found |") in text
    assert "the learning controller (neural RL) and MPC cannot be told apart" in text
    assert "more robust than MPC" not in text and "less robust than MPC" not in text
    assert ("**Answer.** At sigma = 0.1 the lowest mean is neural RL's (14.5, the limit being "
            "5.0), level with MPC's;") in text


def test_paired_differences_pair_the_same_trial_number_fault_and_seed():
    first = [trial(k, v) for k, v in enumerate([10.0, 12.0, 14.0, 99.0, 50.0])]
    second = [trial(k, v) for k, v in enumerate([9.0, 10.0, 11.0, 0.0])]
    first[3].excluded = "aborted"     # not counted: no pair
    first[4].fault = "leak T2"        # no trial 4 in second anyway
    second[2].seed = 77               # another plant seed: not the same trial
    found = paired(first, second)
    assert found.trials == (2,) and found.mean == pytest.approx(1.5)  # 10-9 and 12-10
    assert (found.low, found.high) == pytest.approx((1.5 - 12.706 * np.sqrt(0.5) / np.sqrt(2),
                                                     1.5 + 12.706 * np.sqrt(0.5) / np.sqrt(2)))
    assert not found.identical and not found.constant
    assert paired(first[:1], second) is None  # one pair: no interval


def test_trials_left_out_for_one_reason_read_as_one_reason_with_its_classes():
    refusal = "controller refused: neural_rl does not act on '{}'; aborted"
    trials = [trial(k, 0.0) for k in range(5)]
    for t, fault in zip(trials, ("pump_failure T1", "pump_failure T2", "sensor_stuck T2",
                                 "leak TLA", "leak TLA")):
        t.fault, t.excluded = fault, refusal.format(fault)
    trials[3].excluded = "missed deadlines"
    trials[4].excluded = ""
    condition = EvaluatedCondition("c", "neural_rl", 0.0, "sensor", 1.0, "", "d", trials)
    assert [(e.reason, e.classes, e.trials) for e in condition.left_out()] == [
        ("controller refused: neural_rl does not act on the trial's fault; aborted",
         ("pump_failure", "sensor_stuck"), 3),
        ("missed deadlines", ("leak",), 1)]
    # summary.csv keeps every reason word for word
    assert summarize(condition)["excluded_reasons"].count("controller refused") == 3


def faults_campaign() -> list[EvaluatedCondition]:
    """MPC, misled by a biased sensor (30 where it would be 0), and all_open, which reads
    no sensor: three trials of each class, alike within a class (sigma 0)."""
    conditions = []
    for index, (kind, biased) in enumerate((("mpc", 30.0), ("all_open", 0.0))):
        trials = [trial(k, biased if k < 3 else 0.0) for k in range(6)]
        for t in trials:
            t.controller, t.fault = kind, "sensor_bias T1" if t.trial < 3 else "none"
        conditions.append(EvaluatedCondition(f"{index:02d}_{kind}", kind, 0.0, "sensor", 1.0,
                                             "", "d", trials, planned=6))
    return conditions


def test_the_faults_findings_are_one_sentence_over_a_table_of_differences(tmp_path):
    text = written(tmp_path, faults_campaign())
    findings = text[text.index("**Findings.**"):text.index("## A representative")]
    assert findings.startswith(
        "**Findings.** At sigma = 0, told the truth, a faulty sensor raises the maximum "
        "imbalance of MPC, not that of all_open.\n")
    assert findings.count("Welch's") == 1  # the method, once
    assert "| comparison | difference | interval | verdict |" in findings
    assert ("| MPC: sensor_bias - none | +30.0 | deterministic: 3 identical trials | higher |"
            in findings)
    assert ("| all_open: sensor_bias - none | +0.0 | deterministic: 3 identical trials | "
            "no difference found |") in findings
    assert "[+30.0, +30.0]" not in text


def learner_campaign() -> list[EvaluatedCondition]:
    """MPC and neural_rl at sigma 0, three trials of each class: on leak T1 F=4 neural RL
    is 10, 8 and 12 below MPC's 40, on leak T1 it is 25 to MPC's 20 on every trial, on
    none the two are 0 alike."""
    values = {"mpc": [40.0, 40.0, 40.0, 20.0, 20.0, 20.0, 0.0, 0.0, 0.0],
              "neural_rl": [30.0, 32.0, 28.0, 25.0, 25.0, 25.0, 0.0, 0.0, 0.0]}
    conditions = []
    for index, kind in enumerate(("mpc", "neural_rl")):
        trials = [trial(k, v) for k, v in enumerate(values[kind])]
        for t in trials:
            t.controller = kind
            t.fault = ("leak T1 F=4", "leak T1", "none")[t.trial // 3]
        conditions.append(EvaluatedCondition(f"{index:02d}_{kind}", kind, 0.0, "sensor", 1.0,
                                             "", "d", trials, planned=9))
    return conditions


def test_the_faults_section_says_where_the_learner_beats_mpc_with_paired_intervals(tmp_path):
    text = written(tmp_path, learner_campaign())
    part = text[text.index("**Where a learner beats MPC.**"):text.index("**Findings.**")]
    assert part.startswith(
        "**Where a learner beats MPC.** Told the truth, neural RL (trained on every fault "
        "class) has a lower maximum imbalance than N = 1 MPC on leak F=4 at sigma = 0, "
        "a higher one on leak at sigma = 0; elsewhere no difference is found.\n")
    # the paired differences -10, -8, -12: mean -10, t(2) 4.303 * 2 / sqrt(3) = 4.97
    assert ("| leak F=4, sigma = 0: neural RL - MPC | -10.0 | [-15.0, -5.0], 3 paired "
            "trials | lower |") in part
    assert ("| leak, sigma = 0: neural RL - MPC | +5.0 | deterministic: 3 identical "
            "trials | higher |") in part
    assert ("| none, sigma = 0: neural RL - MPC | +0.0 | deterministic: 3 identical "
            "trials | no difference found |") in part


def test_a_difference_says_when_its_trials_did_not_vary():
    def trials(values, fault="leak TLA"):
        found = [trial(k, v) for k, v in enumerate(values)]
        for t in found:
            t.fault = fault
        return found
    # the same difference in every pair, over trials that differ: no width, but not alike
    constant = paired(trials([10.0, 20.0, 30.0]), trials([9.0, 19.0, 29.0]))
    assert constant.constant and not constant.identical and constant.verdict == "higher"
    assert tables.interval(constant) == "the same difference in all 3 paired trials"
    # every trial alike on each side
    alike = paired(trials([4.0, 4.0]), trials([4.0, 4.0]))
    assert alike.identical and alike.verdict == ""
    assert tables.interval(alike) == "deterministic: 2 identical trials"
    # a rounding apart (a fault-free trial 5.7e-14 out of balance) is no difference; 1e-6 is
    rounded = paired(trials([5.684341886080802e-14] * 2), trials([0.0, 0.0]))
    assert rounded.identical and rounded.verdict == ""
    assert paired(trials([1e-6, 1e-6]), trials([0.0, 0.0])).verdict == "higher"
    # a measured interval: (-4, +3, -4, +3), as in the plain answer's test
    varied = paired(trials([16.0, 13.0, 16.0, 13.0]), trials([20.0, 10.0, 20.0, 10.0]))
    assert tables.interval(varied) == "[-6.9, +5.9], 4 paired trials"


def test_the_report_draws_without_pyplot_or_a_backend_of_its_own():
    code = ("import sys, matplotlib\n"
            "def refuse(*args, **kwargs): raise AssertionError('matplotlib.use called')\n"
            "matplotlib.use = refuse\n"
            "import c130_bringup.analysis.report.document\n"
            "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_a_bag_that_names_no_known_diagnosis_is_refused_by_name(tmp_path):
    assert _diagnosis_of({}, tmp_path) is Diagnosis.ORACLE  # a bag from before diagnosers
    assert _diagnosis_of({"diagnosis": "diagnoser"}, tmp_path).by_diagnoser
    with pytest.raises(EvaluationError, match="records the diagnosis 'psychic'"):
        _diagnosis_of({"diagnosis": "psychic"}, tmp_path)


def arm(name, kind="mpc", noise=0.0, maxima=(10.0, 20.0), faults=("leak TLA", "leak TLA"),
        **fields):
    """A condition of ``kind`` whose trial k ran ``faults[k]`` and reached ``maxima[k]``;
    ``fields``: EvaluatedCondition's own (horizon, estimator, diagnosis, ...)."""
    trials = [trial(k, value) for k, value in enumerate(maxima)]
    for t, fault in zip(trials, faults):
        t.controller, t.fault, t.noise = kind, fault, noise
    fields.setdefault("horizon", 1 if kind == "mpc" else "")
    return EvaluatedCondition(name, kind, noise, "sensor", fields.pop("density", 1.0),
                              fields.pop("epsilon", ""), "d", trials, planned=len(trials),
                              **fields)


def told_by(condition, said):
    """``condition``'s trials diagnosed as a diagnoser would: trial k told ``said[k]`` at
    step 3, and what that cost where the diagnoser says (ours does, a user's need not)."""
    for t, scenario in zip(condition.trials, said):
        t.diagnosed = scenario
        t.diagnosis = metrics.diagnosis_metrics(faults.parse(t.fault),
                                                [(-1, faults.parse("none")),
                                                 (3, faults.parse(scenario))])
        ours = not condition.diagnoser_command
        t.diagnosis |= {"diagnosis_ms": 0.5 if ours else "",
                        "diagnosis_evaluations": 64.0 if ours else "",
                        "malformed_diagnoses": 0}
    return condition


USERS = "python3 examples/tutorial_diagnoser.py"


def test_a_condition_is_labelled_by_everything_but_its_noise_that_tells_it_apart():
    assert arm("a").full_label == "MPC"
    assert arm("a", horizon=3, estimator="kalman").full_label == "MPC N=3 + estimator"
    assert arm("a", "online_rl", density=0.5, epsilon=0.4).full_label == "online RL"
    assert arm("a", "online_rl", density=0.2, epsilon=0.2).full_label == \
        "online RL, rho=0.2, epsilon=0.2"
    assert arm("a", "offline_rl", parameters=(("episode_order", "random"),)).label == \
        "offline RL, episode_order=random"
    assert arm("a", dt=0.5).label == "MPC, dt=0.5"
    users = arm("a", diagnosis=Diagnosis.DIAGNOSER, diagnoser_command=USERS)
    assert (users.label, users.full_label) == ("MPC", "MPC, diagnoser tutorial_diagnoser.py")
    assert arm("a", diagnosis=Diagnosis.DIAGNOSER).full_label == "MPC, our diagnoser"
    assert arm("a", diagnosis=Diagnosis.NONE).full_label == "MPC, no diagnosis"
    assert arm("a", detection_delay=5, diagnosed_fault=-2).full_label == \
        "MPC, delay 5, neighbour blamed"
    node = arm("a", "tutorial_all_open", command="python3 examples/tutorial_all_open.py")
    assert node.full_label == "tutorial_all_open" and node.family() == "table1"
    # a bag of before horizons were recorded: the default, not a horizon of its own
    assert arm("a", horizon="").full_label == "MPC"


def leak_campaign() -> list[EvaluatedCondition]:
    """MPC told by a user's diagnoser (first, as a campaign may have it), by ours, by the
    oracle, and with N = 2, on a leak of a magnitude beyond the paper's and a fault-free
    trial: the user's diagnoser is wrong both times, ours right."""
    fault_list = ("leak TLA F=4", "none")
    return [told_by(arm("00_users", maxima=(40.0, 9.0), faults=fault_list,
                        diagnosis=Diagnosis.DIAGNOSER, diagnoser_command=USERS),
                    ("leak T3", "leak T1")),
            told_by(arm("01_ours", maxima=(30.0, 0.0), faults=fault_list,
                        diagnosis=Diagnosis.DIAGNOSER), ("leak TLA F=4", "none")),
            arm("02_oracle", maxima=(20.0, 0.0), faults=fault_list),
            arm("03_horizon2", maxima=(25.0, 0.0), faults=fault_list, horizon=2)]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # no bags to replay ours over
def test_the_true_diagnosis_holds_the_oracle_alone_and_no_two_diagnosers_are_pooled(tmp_path):
    text = written(tmp_path, leak_campaign())
    faults_section = text[text.index("## Faults beyond leaks"):text.index("## Diagnosis")]
    assert "The fault classes of this campaign (model.md, \"Faults beyond leaks\"): leak " \
        "F=4, none;" in faults_section
    # the user's diagnoser (40) and ours (30) are no column of "the true diagnosis"
    assert "| fault class | MPC | MPC N=2 |" in faults_section
    assert "| leak F=4 | 20.0 (" in faults_section and "40.0" not in faults_section
    assert "diagnoser" not in faults_section.split("(a diagnoser's arms are")[1]
    diagnosis_section = text[text.index("## Diagnosis"):text.index("## Every condition")]
    assert ("| diagnoser tutorial_diagnoser.py | leak | 0 | 1 | 100% | 3 | 3 | 0% | 0 of 1 |"
            in diagnosis_section)
    assert "| our diagnoser | leak | 0 | 1 | 100% | 3 | 3 | 100% | 0 of 1 |" in diagnosis_section
    assert "| diagnoser tutorial_diagnoser.py | none | 0 | 1 | - | - | - | 0% | 1 of 1 |" \
        in diagnosis_section
    # each diagnoser's own row beside the same arm told by the oracle: (40 + 9) / 2 = 24.5
    # and (30 + 0) / 2 = 15 over (20 + 0) / 2 = 10
    assert "| MPC | diagnoser tutorial_diagnoser.py | 0 | 2 |  | 24.5 [" in diagnosis_section
    assert "| 10.0 [0*, 137.1] | 2.45 |" in diagnosis_section
    assert "| MPC | our diagnoser | 0 | 2 |  | 15.0 [" in diagnosis_section
    assert "| our diagnoser | none | 0 | 1 | - | - | - | 100% | 0 of 1 |" in diagnosis_section
    assert "diagnoser tutorial_diagnoser.py reports none; our diagnoser's, 0.500 ms and 64 " \
        "model evaluations a step" in diagnosis_section


def plan(directory, conditions):
    """A campaign.json planning ``conditions`` (name, planned trials), none run yet."""
    (directory / "campaign.json").write_text(json.dumps({"conditions": [
        {"condition": name, "controller": "mpc", "noise": 0.0, "noise_mode": "sensor",
         "density": 1.0, "epsilon": "", "identity_digest": "d", "planned_trials": trials,
         "status": "pending"} for name, trials in conditions]}))


def test_a_condition_directory_the_campaign_no_longer_plans_is_named_and_not_read(tmp_path):
    plan(tmp_path, [("00_mpc_sigma0_sensor_rho1_horizon3", 2)])
    old = tmp_path / "00_mpc_sigma0_sensor_rho1_horizon2" / "bag"
    old.mkdir(parents=True)
    (old / "bag_0.mcap").write_bytes(b"not a bag")  # read, it would refuse the campaign
    conditions, leftovers = read_campaign(tmp_path)
    assert [(c.name, c.status) for c in conditions] == [
        ("00_mpc_sigma0_sensor_rho1_horizon3", "missing: no bag")]
    assert leftovers == ["00_mpc_sigma0_sensor_rho1_horizon2"]
    text = document.write(evaluation(tmp_path, conditions, [summarize(c) for c in conditions],
                                     leftovers=leftovers)).read_text()
    assert "Missing or incomplete: 1 of 1 conditions." in text
    assert (f"Left out: 1 condition directory campaign.json no longer plans (an earlier "
            f"config's), `00_mpc_sigma0_sensor_rho1_horizon2`; `rm -r {tmp_path}/"
            "00_mpc_sigma0_sensor_rho1_horizon2` removes it.") in text


def test_the_report_counts_what_the_campaign_plans(tmp_path):
    assert "Every condition campaign.json plans (2) is here with all its trials." in written(
        tmp_path, [arm("00_a"), arm("01_b", horizon=2)])
    unplanned = [arm("00_a"), arm("01_b", horizon=2)]
    for condition in unplanned:
        condition.planned = None
    assert (f"Every condition under `{tmp_path}` (2; no campaign.json says what was planned) "
            "is here") in written(tmp_path, unplanned)


def test_a_users_node_is_read_from_what_the_plant_applied_and_measured(tmp_path):
    node = arm("01_tutorial_all_open", "tutorial_all_open", maxima=(30.0, 32.0),
               command="python3 examples/tutorial_all_open.py")
    for t in node.trials:  # it reports no decisions; reading took what the plant applied
        t.mean_decision_ms = t.evaluations_per_step = float("nan")
        t.actions = np.full(25, 63)
    numbers = evaluation(tmp_path, [arm("00_mpc"), node], [summarize(arm("00_mpc")),
                                                          summarize(node)])
    assert list(numbers.paper.representative) == ["MPC", "tutorial_all_open"]
    text = document.write(numbers).read_text()
    assert "| tutorial_all_open *(applied)* | 50 | 1 | 111111 (100%) |" in text
    assert "| 0.500 *(response)* | - | 0.50, 0.90 |" in text
    assert tables.RESPONSE_NOTE in text
    assert "the valves the controller chose (for a node of yours, those the plant applied)" \
        in text


def test_the_policy_table_keeps_each_horizon_and_the_estimator_apart(tmp_path):
    conditions = [arm("00_n1"), arm("01_n2", horizon=2), arm("02_n3", horizon=3),
                  arm("03_kalman", estimator="kalman")]
    for index, condition in enumerate(conditions):
        for t in condition.trials:
            t.actions = np.full(25, index)
    policies = evaluation(tmp_path, conditions, [summarize(c) for c in conditions]).paper.policies
    assert {label: p.most_chosen for label, p in policies.items()} == {
        "MPC": (("000000", 1.0),), "MPC N=2": (("000001", 1.0),),
        "MPC N=3": (("000010", 1.0),), "MPC + estimator": (("000011", 1.0),)}


def test_beyond_the_paper_appears_with_its_tables_and_says_what_they_compare(tmp_path):
    # an estimator at one noise level, and MPC told by our diagnoser or nobody: no table
    # of the section's (the diagnoser's conditions are the diagnosis section's)
    single = [arm("00_mpc"), arm("01_kalman", estimator="kalman"),
              arm("02_nobody", diagnosis=Diagnosis.NONE)]
    assert "## Beyond the paper" not in written(tmp_path, single)
    late = [arm("00_mpc"), arm("01_late", maxima=(15.0, 25.0), detection_delay=5)]
    text = written(tmp_path, late)
    section = text[text.index("## Beyond the paper"):text.index("## A representative")]
    assert section.startswith("## Beyond the paper\n\nBelow, each arm under a late or wrong "
                              "diagnosis, told the fault by the oracle (the fault injector).\n")
    assert "estimator" not in section and "neural" not in section and "dashed" not in section
    assert "**A late or wrong diagnosis** (sigma = 0; mean maximum imbalance" in section
    assert "| MPC | 15.0 [0*, 78.5] | 20.0 [0*, 83.5] |" in section
    # late at two noise levels: each beside the timely one at its own
    late += [arm("02_mpc", noise=0.05, maxima=(30.0, 40.0)),
             arm("03_late", noise=0.05, maxima=(35.0, 45.0), detection_delay=5)]
    section = written(tmp_path, late).split("**A late or wrong diagnosis**")[1]
    assert "| controller | sigma | timely, correct | delay 5 |" in section
    assert "| MPC | 0 | 15.0 [0*, 78.5] | 20.0 [0*, 83.5] |" in section
    assert "| MPC | 0.05 | 35.0 [0*, 98.5] | 40.0 [0*, 103.5] |" in section


def test_the_combined_case_compares_like_with_like_and_says_who_ran_elsewhere(tmp_path):
    conditions = [arm("00_rl", "online_rl", 0.05, density=0.5, epsilon=0.4),
                  arm("01_mpc", noise=0.05)]
    text = written(tmp_path, conditions)
    combined = text[text.index("## The combined case"):text.index("## What policy")]
    assert "| online RL | sensor |" in combined and "| MPC | sensor |" not in combined
    assert "Not in this table: MPC, which ran at sigma = 0.05 only at rho = 1 (the table " \
        "compares like with like" in combined
    conditions.append(arm("02_mpc", noise=0.05, density=0.5))
    combined = written(tmp_path, conditions).split("## The combined case")[1]
    assert "| MPC | sensor |" in combined and "Not in this table" not in combined


def test_small_samples_get_a_word_of_caution_and_intervals_stop_at_0(tmp_path):
    conditions = [arm("00_two", maxima=(0.0, 10.0)),
                  arm("01_three", maxima=(10.0, 12.0, 14.0), faults=("leak TLA",) * 3)]
    text = written(tmp_path, conditions)
    assert ("**Small samples.** 1 condition counts 2 trials, 1 condition counts 3 trials. "
            "Student's t stretches the standard error 12.7 times at n = 2 and 4.3 times at "
            "n = 3 into the 95% interval") in text
    # 0 and 10: mean 5, sd sqrt(50), t(1) = 12.706: 5 -+ 12.706 * 5 = [-58.5, 68.5]
    assert "| 00_two | 2 | 0 | 5.0 [0*, 68.5] |" in text
    # 10, 12, 14: mean 12, sd 2, t(2) = 4.303: 12 -+ 4.303 * 2 / sqrt(3) = [7.0, 17.0]
    assert "| 01_three | 3 | 0 | 12.0 [7.0, 17.0] |" in text
    assert tables.CUT_NOTE in text
    assert summarize(conditions[0])["max_imbalance_ci_low"] == pytest.approx(5 - 12.706 * 5,
                                                                             abs=1e-3)
    assert tables.mean_interval(4.0, float("nan"), float("nan")) == "4.0 (1 trial: no interval)"


def test_a_small_campaign_gets_a_figure_of_each_condition_and_a_trial_at_its_noise(tmp_path):
    text = written(tmp_path, [arm("00_mpc", noise=0.05), arm("01_all_open", "all_open", 0.05)])
    assert "![conditions](fig_conditions.png)" in text
    assert (tmp_path / "fig_conditions.png").stat().st_size > 0
    assert "## A representative trial per controller (sigma = 0.05)" in text


def test_the_thresholds_label_the_trade_off_axis_and_no_two_labels_overlap(tmp_path):
    curve = [(threshold, 1.0, 0.1) for threshold in trade_off.THRESHOLDS]
    fig = figures.trade_off_figure(tmp_path / "fig.png", {0.0: curve, 0.05: curve})
    renderer = FigureCanvasAgg(fig).get_renderer()
    for ax in fig.axes:
        assert [t.get_text() for t in ax.get_xticklabels()] == ["2", "4", "8", "12", "24", "48"]
        shown = [t.get_window_extent(renderer) for t in
                 ax.get_xticklabels() + ax.get_xticklabels(minor=True) if t.get_text()]
        assert not any(a.overlaps(b) for i, a in enumerate(shown) for b in shown[i + 1:])
