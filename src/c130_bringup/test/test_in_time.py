"""The report's section "Time and compute" from hand-made conditions: sweeps by knob, who
wins at each value by a paired difference, the Pareto front of score against compute, and
realtime's measured delays."""
from __future__ import annotations

import numpy as np
import pytest

from c130_bringup.analysis.evaluation import evaluation
from c130_bringup.analysis.in_time import in_time, knob_value, timed
from c130_bringup.analysis.limits import Floor
from c130_bringup.analysis.report import document
from c130_bringup.analysis.results import EvaluatedCondition, TrialRecord
from c130_bringup.analysis.summary import summarize
from c130_ftc_controllers import registry

FAULT = "leak TLA"


def condition(index, kind, maxima, evaluations=64.0, delays=None, **fields):
    trials = [TrialRecord(f"{index:02d}", kind, 0.0, "sensor", 1.0, "", k, k, FAULT, FAULT, 25,
                          value, 10 * value, 1.0, k, 0.1, evaluations, 0.5, 0.9, "completed",
                          {}, "", np.zeros(3), np.zeros(2, dtype=int))
              for k, value in enumerate(maxima)]
    for t, delay in zip(trials, delays or []):
        t.mean_applied_delay, t.max_applied_delay = delay, 2.5 * delay
    density = registry.defaults(kind).get("density", 1.0)  # its Table 1 value
    return EvaluatedCondition(f"{index:02d}_{kind}", kind, 0.0, "sensor", density, "", "d",
                              trials, planned=len(trials), **fields)


def campaign():
    return [condition(0, "mpc", [5, 6, 7]),
            condition(1, "mpc", [9, 10, 11], control_period=2.0),
            condition(2, "online_rl", [8, 9, 10], evaluations=500.0),
            condition(3, "online_rl", [8, 9, 11], evaluations=500.0, control_period=2.0),
            condition(4, "mpc", [7, 8, 9], evaluations=4160.0, horizon=2),
            condition(5, "mpc", [6, 7, 8], rate=4.0, delays=[0.1, 0.2, 0.3])]


def test_a_condition_is_timed_only_off_the_papers_time():
    mpc, slow, _, _, deeper, realtime = campaign()
    assert [timed(c) for c in (mpc, slow, deeper, realtime)] == [False, True, False, True]
    assert knob_value(mpc, "evaluation_budget") == float("inf")
    assert knob_value(slow, "control_period") == 2.0
    assert slow.label == "MPC, period=2" and slow.label_apart("control_period") == "MPC"


def test_the_arms_leave_out_a_setting_every_timed_condition_shares_and_the_section_says_it():
    quarter = [condition(0, "mpc", [5, 6, 7], dt=0.25),
               condition(1, "mpc", [9, 10, 11], dt=0.25, control_period=2.0),
               condition(2, "online_rl", [8, 9, 10], dt=0.25, control_period=2.0)]
    numbers = in_time([(c, summarize(c)) for c in quarter], Floor())
    assert numbers.shared == "dt=0.25"
    assert set(numbers.sweeps[0].sweep.points) == {"MPC"}  # not "MPC, dt=0.25"
    mixed = in_time([(c, summarize(c)) for c in campaign()], Floor())
    assert mixed.shared == ""


def test_each_value_of_a_knob_has_its_winner_by_a_paired_difference():
    numbers = in_time([(c, summarize(c)) for c in campaign()], Floor())
    (period,) = numbers.sweeps
    assert period.knob == "control_period"
    assert set(period.sweep.points) == {"MPC", "online RL"}  # N=2 and realtime: one value
    at_1, at_2 = period.winners
    assert (at_1.value, at_1.best, at_1.best_mean) == (1.0, "MPC", 6.0)
    assert at_1.comparison.difference.mean == -3.0 and at_1.comparison.difference.constant
    # at 2: online RL 9.33 against MPC 10, paired -1, -1, 0: mean -2/3, sd 0.577, t(2) 4.303
    assert (at_2.best, at_2.comparison.second) == ("online RL", "MPC")
    d = at_2.comparison.difference
    assert d.mean == pytest.approx(-2 / 3)
    assert (d.low, d.high) == pytest.approx((-2 / 3 - 4.303 * 0.57735 / 3 ** 0.5,
                                              -2 / 3 + 4.303 * 0.57735 / 3 ** 0.5), abs=1e-3)
    assert d.verdict == ""


def test_the_pareto_front_keeps_the_points_no_cheaper_one_beats():
    numbers = in_time([(c, summarize(c)) for c in campaign()], Floor())
    assert numbers.compute_at == (1.0, 1.0)
    fronts = {p.label: p.front for p in numbers.compute}
    # MPC N=1 (64 evaluations, mean 6) beats N=2 (4,160, mean 8); online RL is alone
    assert fronts == {"MPC": True, "MPC N=2": False, "online RL": True}


def test_realtime_conditions_report_their_measured_delays():
    (late,) = in_time([(c, summarize(c)) for c in campaign()], Floor()).realtime
    assert (late.label, late.rate, late.trials) == ("MPC, realtime=4", 4.0, 3)
    assert late.delay[0] == pytest.approx(0.2)
    assert late.worst == pytest.approx(0.75) and late.missed == 1.0


def test_the_section_says_who_wins_and_leaves_timed_conditions_out_of_the_others(tmp_path):
    conditions = campaign()
    text = document.write(evaluation(tmp_path, conditions, [summarize(c) for c in conditions])
                          ).read_text()
    assert text.index("## Time and compute") < text.index("## Every condition")
    assert ("| control period | 1 | all | **MPC**, lower than online RL | 6.0 | -3.0 | "
            "the same difference in all 3 paired trials | lower |") in text
    assert "| control period | 2 | all | online RL and MPC, not told apart | 9.3 | -0.7 |" in text
    assert "| MPC, realtime=4 | 4 | 1 | 3 | 0.200 [0*, 0.448] | 0.750 | 1.00 |" in text
    assert ("**Answer.** Which controller wins under which budget of time and compute, by its "
            "mean maximum imbalance and a paired difference with the next: Against the control "
            "period, at 1 MPC is lowest (below online RL); at 2 online RL and MPC are not told "
            "apart.") in text
    for figure in ("fig_time.png", "fig_compute.png"):
        assert (tmp_path / figure).stat().st_size > 0
    faults = text[text.index("## Faults"):text.index("## Every condition")] \
        if "## Faults" in text else ""
    assert "period=2" not in faults and "realtime" not in faults
