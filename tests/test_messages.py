"""What bringup, campaign and evaluate tell a user on the command line: where the nodes'
logs are, the lines a node logged at level ERROR (a refused publisher, which the trial
runs on without), what the diagnoser said and when, and what evaluate reads."""
from __future__ import annotations

import re
import shlex
import subprocess
from pathlib import Path

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.campaign.in_process import predicted, prognoser_of, simulate_trial
from c130_bringup.experiment.conditions import Condition
from c130_bringup.graph import processes
from c130_bringup.graph.domains import claimed_domain_id
from c130_bringup.graph.trial_client import ros_session
from c130_fuel_sim import faults, protocol
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import simulate
from c130_ftc_controllers.diagnoser import Diagnoser

ROOT = Path(__file__).resolve().parents[1]


def troubleshooting_refusal() -> str:
    """The refusal docs/troubleshooting.md quotes, word for word (its code block)."""
    text = (ROOT / "docs" / "troubleshooting.md").read_text()
    return re.search(r"^```\n(\[ERROR\] .*refused the volatile publisher.*)\n```$", text,
                     re.M)[1]


class RogueDiagnoser(Node):
    """A diagnoser written with ``create_publisher(Msg, topic, 10)``: volatile, which the
    controllers' transient-local readers of /fuel/diagnosis refuse."""

    def __init__(self, **kwargs):
        super().__init__("rogue_diagnoser", **kwargs)
        self.publisher = self.create_publisher(DiagnosticArray, protocol.DIAGNOSIS, 10)


@pytest.fixture(scope="module")
def bringup(tmp_path_factory):
    """A bringup of MPC, our diagnoser and our prognoser on a T2 leak, beside the rogue diagnoser of
    docs/troubleshooting.md: (its CompletedProcess, its directory). Three trials: the
    controller finds the rogue when discovery does, which the graph does not wait for (on
    a loaded machine one trial was over before it had, once in five)."""
    run_dir = tmp_path_factory.mktemp("bringup") / "one"
    with claimed_domain_id() as domain_id, ros_session(domain_id) as session:
        session.add(RogueDiagnoser)
        result = processes.run(["ros2", "run", "c130_bringup", "bringup", "--controller", "mpc",
                                "--fault", "2", "--diagnosis", "diagnoser", "--prognoser",
                                "ours", "--trials", "3", "--bag", str(run_dir / "bag")], 180,
                               env={"ROS_DOMAIN_ID": str(domain_id)})
    assert result.returncode == 0, result.stderr
    return result, run_dir


def test_bringup_says_where_the_nodes_logs_are(bringup):
    result, run_dir = bringup
    assert f"logs: {run_dir / 'logs'}\n" in result.stdout
    assert (run_dir / "logs" / "controller.log").is_file()


def test_bringup_prints_a_nodes_refusal_as_troubleshooting_quotes_it(bringup):
    result, run_dir = bringup
    assert troubleshooting_refusal().startswith("[ERROR] [mpc]: /fuel/diagnosis: ")
    assert f"bringup: {run_dir / 'logs' / 'controller.log'}: {troubleshooting_refusal()}\n" \
        in result.stderr


def test_bringup_with_the_diagnoser_says_what_it_said_after_which_step(bringup):
    result, _ = bringup
    # in-process, the same trial (noise 0, seeds 0): "none" at the start, the leak after step 1
    run = simulate(registry.build("mpc"), "leak T2", diagnoser=Diagnoser())
    assert [(t.decided_step, str(t.scenario)) for t in run.diagnoses if t.changed] == \
        [(1, "leak T2")]
    assert str(run.diagnoses[0].scenario) == "none"
    for trial in range(3):  # noise 0: the same every trial
        assert (f"trial {trial}: the diagnoser said none at the start; leak T2 after step 1 "
                "(the truth: leak T2)\n") in result.stdout


def test_bringup_with_our_prognoser_says_the_end_it_predicted_as_in_process(bringup):
    result, run_dir = bringup
    condition = Condition(0, "mpc", trials=3, diagnosis="diagnoser", prognoser="ours")
    for trial in recorded_trials(Bag(run_dir / "bag")):
        seed = int(trial.started["seed"])
        expected = simulate_trial(condition, trial.scenario, seed, 0)
        foreseen = predicted(condition, prognoser_of(condition, 0),
                             faults.parse(trial.scenario), expected, seed)
        said = [f"{foreseen[k].channels()[0]:.1f} s at {k:g} s"
                for k in (0, len(foreseen) // 2, len(foreseen) - 1)]
        assert (f"trial {trial.number}: the prognoser predicted its end at {', '.join(said)} "
                f"(it ended at {len(foreseen) - 1:g} s)\n") in result.stdout


def test_bringup_refuses_our_prognoser_beside_a_node_of_the_users():
    refused = processes.run(["ros2", "run", "c130_bringup", "bringup", "--command",
                             "python3 x.py", "--prognoser", "ours"], 60)
    assert refused.returncode == 2
    assert "--prognoser ours predicts under a twin of our controller" in refused.stderr


def test_evaluate_on_a_bringups_directory_says_how_to_make_a_campaign_of_it(bringup):
    _, run_dir = bringup
    refused = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(run_dir)], 120)
    assert refused.returncode == 1
    assert refused.stderr.startswith(f"evaluate: no condition bags under {run_dir}; evaluate "
                                     "reads a campaign directory, DIR/<condition>/bag")
    advice = re.search(r"`(mkdir [^`]*)`, and evaluate (\S+)$", refused.stderr.strip())
    subprocess.run(["bash", "-e", "-c", advice[1]], check=True, timeout=60)
    made = processes.run(["ros2", "run", "c130_bringup", "evaluate", advice[2]], 300)
    assert made.returncode == 0, made.stderr
    assert f"evaluate: {advice[2]}: 1 conditions, 3 trials" in made.stdout


ROGUE_ALL_OPEN = f"""
import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import ExternalShutdownException

sys.path.insert(0, {str(ROOT / "examples")!r})
from tutorial_all_open import TutorialAllOpen


class Rogue(TutorialAllOpen):
    # the tutorial's node, which also publishes leaks volatile: the plant refuses them
    def __init__(self):
        super().__init__()
        self.leaks = self.create_publisher(DiagnosticArray, "/fuel/leak", 10)


rclpy.init()
node = Rogue()
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


def test_campaign_prints_the_error_lines_of_the_condition_that_logged_them(tmp_path):
    """One job serves both conditions, so its plant's log is one file: its refusal of
    the rogue node goes under the rogue's condition alone. The rogue's condition runs in
    realtime (about 7 s): the plant refuses the rogue when discovery matches them and names
    it once the graph knows its node, which the trials do not wait for (in lockstep a
    loaded CI machine had ended the condition before then, once)."""
    script = tmp_path / "rogue_all_open.py"
    script.write_text(ROGUE_ALL_OPEN)
    config = tmp_path / "rogue.yaml"
    config.write_text(yaml.safe_dump({"trials": 3, "seed": 1, "faults": [2], "conditions": [
        {"command": f"python3 {shlex.quote(str(script))}", "label": "rogue",
         "mode": "realtime", "rate": 10},
        {"controller": "all_open"}]}))
    out = tmp_path / "out"
    result = processes.run(["ros2", "run", "c130_bringup", "campaign", "--config", str(config),
                            "--out", str(out), "--jobs", "1"], 600)
    assert result.returncode == 0, result.stderr
    refusal = troubleshooting_refusal().replace("[mpc]: /fuel/diagnosis", "[plant]: /fuel/leak") \
        .replace("/rogue_diagnoser", "/tutorial_all_open")
    lines = result.stdout.splitlines()
    (rogue,) = [i for i, line in enumerate(lines) if line.startswith("00_rogue")]
    (all_open,) = [i for i, line in enumerate(lines) if line.startswith("01_all_open")]
    assert lines[rogue + 1:rogue + 2] == [f"    {out / 'logs' / 'job0' / 'plant.log'}: {refusal}"]
    assert not lines[all_open + 1].startswith("    "), lines
