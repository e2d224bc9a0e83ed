"""The cores and the evaluation run without ROS: imported in a fresh interpreter where
rclpy and every ROS message package are made unimportable. And the nodes that compute
nothing start without numba (its import cost each of them ~0.3 s of CPU)."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest
import yaml

ROS_FREE = ["c130_fuel_sim.model", "c130_fuel_sim.fuel_system", "c130_fuel_sim.plant", "c130_fuel_sim.metrics",
            "c130_fuel_sim.protocol", "c130_fuel_sim.parameters", "c130_fuel_sim.limit",
            "c130_fuel_sim.faults", "c130_fuel_sim.scenarios", "c130_fuel_sim.gym_env",
            "c130_fuel_sim.gym_vector", "c130_fuel_sim.rng",
            "c130_ftc_controllers.diagnoser", "c130_ftc_controllers.diagnoser_bank",
            "c130_ftc_controllers.isolability", "c130_ftc_controllers.prognoser",
            "c130_fuel_sim.prognostics",
            "c130_ftc_controllers.trial_steps",
            "c130_ftc_controllers.mpc", "c130_ftc_controllers.rl",
            "c130_ftc_controllers.estimator", "c130_ftc_controllers.neural_rl",
            "c130_ftc_controllers.train_neural_rl", "c130_bringup.analysis.best_achievable",
            "c130_bringup.live.client",
            "c130_ftc_controllers.tree_backup", "c130_ftc_controllers.registry",
            "c130_ftc_controllers.controller", "c130_ftc_controllers.closed_loop",
            "c130_fuel_sim.messages", "c130_fuel_sim.trial_account",
            "c130_bringup.experiment.config", "c130_bringup.experiment.conditions",
            "c130_bringup.experiment.identity", "c130_bringup.experiment.records",
            "c130_bringup.campaign.in_process",
            "c130_fuel_sim.cdr", "c130_bringup.bags.reader", "c130_bringup.bags.trials",
            "c130_bringup.bags.sink", "c130_bringup.bags.writer", "c130_bringup.bags.rosbag2",
            "c130_bringup.analysis.results", "c130_bringup.analysis.evaluate", "c130_bringup.analysis.report.document",
            "c130_bringup.cli", "c130_bringup.cli.bag", "c130_bringup.cli.rates",
            "c130_bringup.cli.messages"]
BLOCKED = ("rclpy", "rcl_interfaces", "builtin_interfaces", "sensor_msgs", "diagnostic_msgs",
           "rosgraph_msgs", "std_srvs", "std_msgs", "rosidl_runtime_py", "ament_index_python")


#: What the recorder, the fault injector and the contract they import must not need.
NUMBA_FREE = ["c130_fuel_sim.fuel_system", "c130_fuel_sim.protocol", "c130_fuel_sim.contract",
              "c130_fuel_sim.parameters", "c130_fuel_sim.node_parameters",
              "c130_fuel_sim.contract_node", "c130_fuel_sim.node_main", "c130_fuel_sim.rclpy_internals",
              "c130_fuel_sim.fault_injector_node", "c130_bringup.bags.recorder_node",
              "c130_bringup.live.node", "c130_bringup.live.server"]


def import_blocking(blocked, code: str) -> subprocess.CompletedProcess:
    guard = textwrap.dedent(f"""
        import importlib.abc, sys
        class Blocked(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in {tuple(blocked)!r}:
                    raise ImportError(f"not here: {{name}}")
        sys.meta_path.insert(0, Blocked())
    """)
    return subprocess.run([sys.executable, "-c", guard + textwrap.dedent(code)],
                          capture_output=True, text=True, timeout=120)


def import_without_ros(code: str) -> subprocess.CompletedProcess:
    return import_blocking(BLOCKED, code)


def test_the_guard_really_blocks_rclpy():
    result = import_without_ros("import c130_fuel_sim.contract")
    assert result.returncode != 0 and "not here: " in result.stderr


@pytest.mark.parametrize("module", ROS_FREE)
def test_imports_without_ros(module):
    result = import_without_ros(f"import {module}")
    assert result.returncode == 0, result.stderr


def test_the_guard_really_blocks_numba():
    result = import_blocking(["numba"], "import c130_fuel_sim.model")
    assert result.returncode != 0 and "not here: numba" in result.stderr


@pytest.mark.parametrize("module", NUMBA_FREE)
def test_the_nodes_that_compute_nothing_import_without_numba(module):
    result = import_blocking(["numba"], f"import {module}")
    assert result.returncode == 0, result.stderr


def test_a_controller_closes_the_loop_without_ros():
    result = import_without_ros("""
        from c130_fuel_sim import metrics, model
        from c130_ftc_controllers import registry
        from c130_ftc_controllers.closed_loop import simulate
        run = simulate(registry.build("mpc"), model.paper_scenario(2))
        print(metrics.trial_metrics(run.true_levels)["max_imbalance"])
    """)
    assert result.returncode == 0, result.stderr
    assert float(result.stdout) > 0


def test_ros2_bag_info_needs_no_ros(tmp_path):
    """``ros2 bag info`` reads the metadata alone: it works where rclpy cannot load."""
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "metadata.yaml").write_text(yaml.safe_dump({
        "rosbag2_bagfile_information": {
            "version": 9, "storage_identifier": "mcap", "message_count": 2,
            "duration": {"nanoseconds": 5}, "starting_time": {"nanoseconds_since_epoch": 0},
            "relative_file_paths": ["bag_0.mcap"], "topics_with_message_count": [
                {"topic_metadata": {"name": "/clock", "type": "rosgraph_msgs/msg/Clock",
                                    "serialization_format": "cdr"}, "message_count": 2}]}}))
    result = import_without_ros(f"""
        from c130_bringup import cli
        raise SystemExit(cli.main(["bag", "info", {str(tmp_path / "bag")!r}]))
    """)
    assert result.returncode == 0, result.stderr
    assert "Topic: /clock | Type: rosgraph_msgs/msg/Clock | Count: 2 |" in result.stdout
