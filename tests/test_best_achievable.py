"""``ros2 run c130_bringup best_achievable``: the limit as CSV, and no controller below it."""
import csv
import io

from c130_bringup.analysis.best_achievable import for_trial, limits
from c130_bringup.graph import processes
from c130_fuel_sim import limit, metrics, model
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import simulate


def test_prints_the_limit_of_each_fault_asked_for_as_csv():
    result = processes.run(["ros2", "run", "c130_bringup", "best_achievable", "--faults", "0",
                            "3", "pump_failure T1 + valve_stuck_closed V1", "--beam", "64"], 120)
    assert result.returncode == 0, result.stderr
    rows = list(csv.DictReader(io.StringIO(result.stdout)))
    assert [row["fault"] for row in rows] == [
        "none", "leak TLA", "pump_failure T1 + valve_stuck_closed V1"]
    assert float(rows[0]["max_imbalance"]) == 0.0 and float(rows[0]["total_imbalance"]) == 0.0
    # a TLA leak: its first step alone would take 100/8 * arm 1 = 12.5; the best valve
    # setting cuts that to 5.0, no later step is worse, and the stderr line says it is exact
    assert abs(float(rows[1]["max_imbalance"]) - 5.0) < 1e-9
    assert "leak TLA: max exact" in result.stderr
    assert float(rows[2]["max_imbalance"]) == limit.search(
        "pump_failure T1 + valve_stuck_closed V1", beam=64).max_imbalance


def test_bad_arguments_are_refused_by_name():
    for bad, problem in (("9", "the paper's fault numbers"), ("leak V1", "leak takes a tank")):
        result = processes.run(["ros2", "run", "c130_bringup", "best_achievable", "--faults",
                                bad], 60)
        assert result.returncode == 2 and "--faults" in result.stderr and problem in \
            result.stderr, result.stderr


def test_no_controller_beats_the_limit_on_the_noiseless_plant():
    scenarios = [*range(1, 7), "pump_failure T1", "leak T1 + valve_stuck_closed V1"]
    floor = limits(scenarios, beam=64)
    for kind in ("mpc", "all_open", "none"):
        for fault in scenarios:
            run = simulate(registry.build(kind), fault)
            assert metrics.max_imbalance(metrics.imbalance_series(run.true_levels)) \
                >= floor[model.canonical(fault)].max_imbalance - 1e-9, (kind, fault)


def test_the_live_views_limit_is_that_of_the_trials_scenario():
    found = for_trial({"scenario": "pump_failure T1", "dt": "1.0"}, beam=64)
    best = limit.search("pump_failure T1", beam=64)
    assert (found["available"], found["fault"], found["max_imbalance"]) == \
        (True, "pump_failure T1", best.max_imbalance)
    assert len(found["imbalance"]) == len(best.actions) + 1
    # an earlier version's start event: the paper's fault number and its leak
    old = for_trial({"fault": "6", "leak_constant": "8.0", "onset_step": "0"}, beam=64)
    assert (old["fault"], old["max_imbalance"]) == \
        ("leak T4", limit.search(6, beam=64).max_imbalance)
    unknown = for_trial({"fault": "pump_failure"}, beam=64)
    assert not unknown["available"] and "no scenario to search" in unknown["reason"]
