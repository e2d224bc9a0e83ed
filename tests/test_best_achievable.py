"""``ros2 run c130_bringup best_achievable``: the limit as CSV, and no controller below it."""
import csv
import io

from c130_bringup.best_achievable import limits

from c130_bringup import processes
from c130_fuel_sim import metrics, model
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
