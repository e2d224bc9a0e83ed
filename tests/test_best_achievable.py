"""``ros2 run c130_bringup best_achievable``: the limit as CSV, and no controller below it."""
import csv
import io

from c130_bringup.best_achievable import for_trial, leak_of, limits

from c130_bringup import processes
from c130_fuel_sim import limit, metrics, model
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import simulate


def test_prints_the_limit_of_each_fault_asked_for_as_csv():
    result = processes.run(["ros2", "run", "c130_bringup", "best_achievable", "--faults", "0",
                            "3", "--beam", "64"], 120)
    assert result.returncode == 0, result.stderr
    rows = list(csv.DictReader(io.StringIO(result.stdout)))
    assert [row["fault"] for row in rows] == ["0", "3"]
    assert float(rows[0]["max_imbalance"]) == 0.0 and float(rows[0]["total_imbalance"]) == 0.0
    # a TLA leak: its first step alone would take 100/8 * arm 1 = 12.5; the best valve
    # setting cuts that to 5.0, no later step is worse, and the stderr line says it is exact
    assert abs(float(rows[1]["max_imbalance"]) - 5.0) < 1e-9
    assert "fault 3: max exact" in result.stderr


def test_bad_arguments_are_refused_by_name():
    result = processes.run(["ros2", "run", "c130_bringup", "best_achievable", "--faults", "9"],
                           60)
    assert result.returncode == 2 and "--faults" in result.stderr


def test_no_controller_beats_the_limit_on_the_noiseless_plant():
    floor = limits(range(1, 7), beam=64)
    for kind in ("mpc", "all_open", "none"):
        for fault in range(1, 7):
            run = simulate(registry.build(kind), model.Leak(fault))
            assert metrics.max_imbalance(metrics.imbalance_series(run.true_levels)) \
                >= floor[fault].max_imbalance - 1e-9, (kind, fault)


def test_the_live_views_limit_reads_the_trials_fault_as_text():
    assert [leak_of(text) for text in ("0", "2", "6", "none", "leak T2", "leak tra")] == \
        [0, 2, 6, 0, 2, 4]
    assert leak_of("7") is None and leak_of("pump_failure T1 + valve_stuck_closed V1") is None
    found = for_trial({"fault": "leak T4", "dt": "1.0"}, beam=64)
    assert (found["available"], found["max_imbalance"]) == \
        (True, limit.search(model.Leak(6), beam=64).max_imbalance)
    assert len(found["imbalance"]) == len(limit.search(model.Leak(6), beam=64).actions) + 1
    unknown = for_trial({"fault": "pump_failure T1"}, beam=64)
    assert not unknown["available"] and "pump_failure T1" in unknown["reason"]
