"""Bring your own controller: a node written as the rclpy tutorials teach, a Python
plugin by entry point, and a policy trained in Gymnasium, each closing the loop through
the DDS graph and each run by a campaign like the built-in controllers."""
from __future__ import annotations

import csv
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray

from c130_bringup.campaign.in_process import simulate_trial
from c130_bringup.experiment.config import load_campaign
from c130_bringup.graph import processes
from c130_bringup.graph.processes import wait_for
from c130_bringup.graph.trial_client import TrialClient
from c130_fuel_sim import model, protocol
from c130_fuel_sim.gym_env import C130FuelEnv
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import simulate
from graph_helpers import Commander

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "examples" / "tutorial_all_open.py"
EXAMPLES = ROOT / "examples" / "c130_example_controllers"


def run_campaign(tmp_path, conditions, env=None, trials=3, faults=(1, 2, 3)):
    config = tmp_path / "arena.yaml"
    config.write_text(yaml.safe_dump({"trials": trials, "seed": 5, "faults": list(faults),
                                      "fault_draw": "sequential", "conditions": conditions}))
    out = tmp_path / "out"
    result = processes.run(["ros2", "run", "c130_bringup", "campaign", "--config", str(config),
                            "--out", str(out), "--jobs", "2"], 600, env=env)
    return config, out, result


def condition_records(out):
    return {p.parent.name: json.loads(p.read_text()) for p in out.glob("*/condition.json")}


def assert_trials_equal_in_process(out, config, condition, trials):
    """Each of the condition's trials, as the campaign recorded it and as its bag holds
    it, is the in-process trial whole: every step's true levels, the step count, every
    metric, completed with no missed deadline."""
    from c130_bringup.bags.reader import Bag
    from c130_bringup.bags.trials import recorded_trials
    from c130_fuel_sim import metrics
    record = condition_records(out)[condition.name]
    bag = recorded_trials(Bag(out / condition.name / "bag"))
    assert len(record["trials"]) == len(bag) == trials
    for trial, recorded in zip(record["trials"], bag):
        expected = simulate_trial(condition, trial["fault"], trial["seed"], config.seed)
        found = metrics.trial_metrics(expected.true_levels)
        np.testing.assert_array_equal(recorded.true_levels, expected.true_levels)
        assert {name: trial[name] for name in protocol.END_METRICS} == \
            {name: found[name] for name in protocol.END_METRICS}
        assert (trial["steps"], trial["outcome"], trial["missed_deadlines"]) == \
            (len(expected.true_levels) - 1, "completed", 0)
    return record


# --- 1. any node that speaks the topic contract -----------------------------------------
def test_a_tutorial_style_node_closes_the_loop_with_no_missed_deadline(launch, session):
    launch("c130_fuel_sim", "plant", {"autostart": False, "command_timeout": 10.0})
    launch("c130_fuel_sim", "fault_injector", {"draw": "sequential", "faults": [1, 2, 3, 4, 5, 6]})
    launch.command([sys.executable, str(TUTORIAL)])
    client = session.add(TrialClient)
    client.wait_ready()
    assert wait_for(lambda: client.command_publishers() >= 1, 30.0), \
        "the plant's command reader never matched the tutorial node's default-QoS publisher"
    for fault in range(1, 7):
        ended = client.wait_trial_end(int(client.start_trial()["trial"]), 60.0)
        assert (ended["outcome"], ended["fault"], ended["missed_deadlines"]) == \
            ("completed", str(fault), "0"), ended
        expected = simulate(registry.build("all_open"), model.paper_scenario(fault),
                            plant_seed=int(ended["seed"])).true_levels
        np.testing.assert_array_equal(client.trial_levels(int(ended["trial"])), expected)
        responses = [float(ms) for ms in ended["response_ms"].split()]
        assert len(responses) == int(ended["steps"]) and min(responses) > 0


def test_a_campaign_runs_a_users_node_and_its_trials_equal_the_built_in_all_open(tmp_path):
    config, out, result = run_campaign(tmp_path, [
        {"controller": "all_open"},
        {"command": f"{sys.executable} {TUTORIAL}", "label": "tutorial_all_open"}])
    assert result.returncode == 0, result.stdout + result.stderr
    config = load_campaign(config)
    evaluated = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)], 120)
    assert evaluated.returncode == 0, evaluated.stderr
    rows = list(csv.DictReader(open(out / "trials.csv")))
    built_in, theirs = (c.name for c in config.conditions)
    by_trial = {(r["condition"], r["trial"]): r for r in rows}
    for trial in map(str, range(3)):
        ours, users = by_trial[(built_in, trial)], by_trial[(theirs, trial)]
        for field in ("fault", "seed", "steps", "max_imbalance", "total_imbalance",
                      "stranded_fuel", "outcome", "missed_deadlines"):
            assert ours[field] == users[field], (trial, field)
        assert users["excluded"] == "" and users["missed_deadlines"] == "0"
    summary = {r["condition"]: r for r in csv.DictReader(open(out / "summary.csv"))}
    assert summary[theirs]["mean_decision_ms"] == "nan"        # it reports no decisions ...
    assert float(summary[theirs]["mean_response_ms"]) > 0      # ... the plant still times it
    assert condition_records(out)[theirs]["identity"]["files"] == {
        str(TUTORIAL): __import__("hashlib").sha256(TUTORIAL.read_bytes()).hexdigest()}


def test_a_transient_local_reader_names_the_volatile_publisher_it_refuses(launch, session):
    node = launch("c130_ftc_controllers", "mpc")
    rogue = session.add(lambda **kw: __import__("rclpy").node.Node("rogue_diagnoser", **kw))
    rogue.create_publisher(DiagnosticArray, protocol.DIAGNOSIS, 10)   # default: volatile
    assert wait_for(lambda: "refused the volatile publisher of /rogue_diagnoser" in
                    node.output(), 30.0), node.output()


# --- 2. a Python controller core as a plugin --------------------------------------------
@pytest.fixture(scope="module")
def example_plugins(tmp_path_factory):
    """The example package built by colcon into a workspace of its own; the environment
    its processes need, and its site-packages on this process's path too."""
    workspace = tmp_path_factory.mktemp("examples_ws")
    built = processes.run(["colcon", "--log-base", str(workspace / "log"), "build",
                           "--base-paths", str(EXAMPLES), "--build-base", str(workspace / "build"),
                           "--install-base", str(workspace / "install")], 300)
    assert built.returncode == 0, built.stdout + built.stderr
    prefix = workspace / "install" / "c130_example_controllers"
    site = next(prefix.glob("lib/python*/site-packages"))
    env = {"PYTHONPATH": f"{site}:{os.environ['PYTHONPATH']}",
           "AMENT_PREFIX_PATH": f"{prefix}:{os.environ['AMENT_PREFIX_PATH']}"}
    sys.path.insert(0, str(site))
    registry.controllers.cache_clear()
    yield env
    sys.path.remove(str(site))
    registry.controllers.cache_clear()


def test_a_plugin_is_known_by_name_and_its_campaign_trials_equal_in_process(example_plugins,
                                                                            tmp_path):
    assert {"mirror_pairs", "learned_policy"} <= set(registry.controllers())
    config, out, result = run_campaign(tmp_path, [{"controller": "mirror_pairs",
                                                   "threshold": 2.0}], env=example_plugins)
    assert result.returncode == 0, result.stdout + result.stderr
    config = load_campaign(config)
    (condition,) = config.conditions
    record = assert_trials_equal_in_process(out, config, condition, trials=3)
    assert record["identity"]["nodes"]["mirror_pairs"]["threshold"] == 2.0


def test_an_unknown_controller_lists_the_plugins_too(example_plugins, tmp_path):
    _, _, result = run_campaign(tmp_path, [{"controller": "mirror_pear"}], env=example_plugins)
    assert result.returncode == 2
    assert "unknown controller 'mirror_pear' (choose from all_open, learned_policy, " \
           "mirror_pairs, mpc," in result.stderr
    generic = processes.run(["ros2", "run", "c130_ftc_controllers", "controller", "nope"], 60,
                            env=example_plugins)
    assert generic.returncode == 2 and "learned_policy, mirror_pairs" in generic.stderr


# --- 3. Gymnasium -----------------------------------------------------------------------
def test_a_gymnasium_episode_equals_the_plant_nodes_trial(launch, session):
    actions = np.random.default_rng(8).integers(0, 64, 60)
    launch("c130_fuel_sim", "plant", {"autostart": False, "seed": 11, "noise_sigma": 0.05,
                                      "command_timeout": 10.0})
    launch("c130_fuel_sim", "fault_injector", {"fault": 2})
    commander = session.add(Commander, policy=lambda measured, k: model.ACTIONS[actions[k]])
    client = session.add(TrialClient)
    client.wait_ready()
    assert wait_for(lambda: client.command_publishers() >= 1, 20.0)
    trial = int(client.start_trial()["trial"])
    client.wait_trial_end(trial, 60.0)

    env = C130FuelEnv(fault=2, noise_sigma=0.05)
    obs, info = env.reset(seed=11)
    measured, true, terminated, k = [obs[:6]], [info["true_levels"]], False, 0
    while not terminated:
        obs, _, terminated, _, info = env.step(actions[k])
        measured.append(obs[:6])
        true.append(info["true_levels"])
        k += 1
    np.testing.assert_array_equal(client.trial_levels(trial), np.array(true))
    np.testing.assert_array_equal([m for _, m in commander.seen], np.array(measured))


def test_train_in_gymnasium_run_in_the_graph_evaluate_from_the_bags(example_plugins,
                                                                     tmp_path):
    policy = tmp_path / "policy.npz"
    trained = processes.run(["ros2", "run", "c130_example_controllers", "train", "--out",
                             str(policy), "--generations", "2", "--population", "6",
                             "--elite", "2"], 300, env=example_plugins)
    assert trained.returncode == 0 and policy.exists(), trained.stdout + trained.stderr
    config, out, result = run_campaign(tmp_path, [{"controller": "learned_policy",
                                                   "policy_file": str(policy)}],
                                       env=example_plugins, trials=2)
    assert result.returncode == 0, result.stdout + result.stderr
    config = load_campaign(config)
    (condition,) = config.conditions
    assert_trials_equal_in_process(out, config, condition, trials=2)
    evaluated = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)], 120)
    assert evaluated.returncode == 0, evaluated.stderr
    assert "learned_policy" in (out / "report.md").read_text()
