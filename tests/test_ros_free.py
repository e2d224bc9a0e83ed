"""The cores and the evaluation run without ROS: imported in a fresh interpreter where
rclpy and every ROS message package are made unimportable."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

ROS_FREE = ["c130_fuel_sim.model", "c130_fuel_sim.plant", "c130_fuel_sim.metrics",
            "c130_fuel_sim.protocol", "c130_fuel_sim.parameters", "c130_fuel_sim.limit",
            "c130_ftc_controllers.mpc", "c130_ftc_controllers.rl",
            "c130_ftc_controllers.estimator", "c130_ftc_controllers.neural_rl",
            "c130_ftc_controllers.train_neural_rl", "c130_bringup.best_achievable",
            "c130_ftc_controllers.tree_backup", "c130_ftc_controllers.registry",
            "c130_ftc_controllers.controller", "c130_ftc_controllers.closed_loop",
            "c130_bringup.experiment", "c130_bringup.in_process", "c130_bringup.bag_reader",
            "c130_bringup.results", "c130_bringup.evaluate", "c130_bringup.report"]
BLOCKED = ("rclpy", "rcl_interfaces", "builtin_interfaces", "sensor_msgs", "diagnostic_msgs",
           "rosgraph_msgs", "std_srvs", "std_msgs", "rosidl_runtime_py", "ament_index_python")


def import_without_ros(code: str) -> subprocess.CompletedProcess:
    guard = textwrap.dedent(f"""
        import importlib.abc, sys
        class NoRos(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in {BLOCKED!r}:
                    raise ImportError(f"ROS is not here: {{name}}")
        sys.meta_path.insert(0, NoRos())
    """)
    return subprocess.run([sys.executable, "-c", guard + textwrap.dedent(code)],
                          capture_output=True, text=True, timeout=120)


def test_the_guard_really_blocks_rclpy():
    result = import_without_ros("import c130_fuel_sim.contract")
    assert result.returncode != 0 and "ROS is not here: " in result.stderr


@pytest.mark.parametrize("module", ROS_FREE)
def test_imports_without_ros(module):
    result = import_without_ros(f"import {module}")
    assert result.returncode == 0, result.stderr


def test_a_controller_closes_the_loop_without_ros():
    result = import_without_ros("""
        from c130_fuel_sim import metrics, model
        from c130_ftc_controllers import registry
        from c130_ftc_controllers.closed_loop import simulate
        run = simulate(registry.build("mpc"), model.Leak(2))
        print(metrics.trial_metrics(run.true_levels)["max_imbalance"])
    """)
    assert result.returncode == 0, result.stderr
    assert float(result.stdout) > 0
