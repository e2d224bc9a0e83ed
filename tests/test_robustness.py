"""A graph that survives bad input and dying nodes (issue: bad input, dying nodes, long
runs). The soak runs from bench/soak.py; the results are tabulated in docs/robustness.md."""
from __future__ import annotations

import fcntl
import math
import os
import signal
import subprocess
from contextlib import contextmanager

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState

from c130_bringup.bags import recorder_node
from c130_bringup.graph import domains, processes
from c130_bringup.graph.processes import NodeProcess, ros_args, wait_for
from c130_bringup.graph.trial_client import TrialClient, ros_session
from c130_fuel_sim import contract, fault_injector_node, model, plant_node, protocol
from c130_fuel_sim.parameters import ParameterError
from c130_fuel_sim.plant import FuelPlant, run_trial
from c130_ftc_controllers import registry
from c130_ftc_controllers.controller_node import ControllerNode
from graph_helpers import Commander, KillAtStep, processes_mentioning


def policy(measured, k):
    return model.ACTIONS[(11 * k + 5) % 64]


class Fuzzer(Node):
    """Answers every measurement with a burst of bad commands, then the valid one."""

    def __init__(self, burst: int, seed: int, **kwargs):
        super().__init__("fuzzer", **kwargs)
        self.rng, self.burst = np.random.default_rng(seed), burst
        self.bad = 0
        self.well_formed = 0  # drawn bad, came out valid or merely late by chance: not sent
        self.last_final_ns = -1  # the previous trial's final state: an answer to it is late
        self.answered = 0     # measurements answered, over the trials
        self.steps = 0
        self.pub = self.create_publisher(JointState, protocol.VALVE_CMD, contract.STREAM_QOS)
        self.sub = self.create_subscription(JointState, protocol.LEVELS, self.on_levels,
                                            contract.COMPLETE_QOS)

    def bad_command(self, stamp_ns: int, dt_ns: int) -> JointState:
        rng, kind = self.rng, self.rng.integers(6)
        names, values, stamp = list(model.VALVES), list(map(float, rng.integers(0, 2, 6))), stamp_ns
        if kind == 0:      # random names and lengths
            length = int(rng.integers(0, 12))
            names = [f"V{int(n)}" for n in rng.integers(0, 9, length)]
            values = list(map(float, rng.integers(0, 2, int(rng.integers(0, 12)))))
        elif kind == 1:    # NaN and infinities
            values[int(rng.integers(6))] = float(rng.choice([math.nan, math.inf, -math.inf]))
        elif kind == 2:    # not 0 or 1
            values[int(rng.integers(6))] = float(rng.uniform(-5, 5)) or 0.5
        elif kind == 3:    # stale: a step already taken (or before the trial)
            stamp = stamp_ns - dt_ns * int(rng.integers(1, 40))
        elif kind == 4:    # future: a step not yet published
            stamp = stamp_ns + dt_ns * int(rng.integers(1, 40))
        else:              # right values, wrong length
            values = values + [0.0]
        msg = contract.channels_msg(contract.sim_time(0, 1.0), names, values)
        stamp = max(stamp, 0)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        return msg

    def on_levels(self, msg):
        if model.is_terminal(protocol.read_channels(msg, model.TANKS)):
            self.last_final_ns = protocol.stamp_ns(msg.header.stamp)
            return  # noise-free: the trial's final state, nothing to answer
        stamp_ns = protocol.stamp_ns(msg.header.stamp)
        for _ in range(self.burst):
            bad = self.bad_command(stamp_ns, 1_000_000_000)
            if list(bad.name) == list(model.VALVES) and len(bad.position) == 6 and \
                    all(v in (0.0, 1.0) for v in bad.position) and \
                    protocol.stamp_ns(bad.header.stamp) in (stamp_ns, self.last_final_ns):
                # by chance: a stale stamp clipped to now, or one that answers the previous
                # trial's final state (late, not bad: the plant ignores it after the end)
                self.well_formed += 1
                continue
            self.pub.publish(bad)
            self.bad += 1
        self.pub.publish(contract.valves_msg(msg.header.stamp, policy(None, self.steps)))
        self.steps += 1
        self.answered += 1


def test_command_fuzzing_never_moves_the_plant_off_the_valid_trajectory(launch, session):
    launch("c130_fuel_sim", "plant", {"autostart": False, "command_timeout": 30.0, "seed": 4})
    launch("c130_fuel_sim", "fault_injector", {"draw": "sequential", "faults": [1, 3, 5]})
    fuzzer = session.add(Fuzzer, burst=40, seed=1)
    client = session.add(TrialClient)
    client.wait_ready()
    assert wait_for(lambda: fuzzer.pub.get_subscription_count() > 0, 20.0)
    steps = 0
    for trial, fault in enumerate((1, 3, 5)):
        fuzzer.steps = 0
        started = client.start_trial()
        ended = client.wait_trial_end(int(started["trial"]), timeout=120.0)
        assert (ended["trial"], ended["fault"]) == (str(trial), str(fault)), ended
        expected = run_trial(FuelPlant(scenario=model.paper_scenario(fault), seed=4 + trial),
                             policy)["true_levels"]
        np.testing.assert_array_equal(client.trial_levels(trial), expected)
        assert (ended["outcome"], ended["missed_deadlines"]) == ("completed", "0")
        steps += int(ended["steps"])
    # 40 bad commands drawn before each answer: every one sent but those that came out
    # well-formed, which only a stale stamp can: clipped to 0 (the first step of trial 0,
    # stamped 0: a sixth of its 40 draws, expected ~7), or on the previous trial's final
    # state (a sixth of a fortieth of the draws of the next trial's first 39 steps)
    assert fuzzer.answered == steps
    assert fuzzer.bad + fuzzer.well_formed == 40 * steps and fuzzer.well_formed < 40
    assert wait_for(lambda: int(client.diagnostics.get("rejected_total", 0)) == fuzzer.bad,
                    30.0), (client.diagnostics.get("rejected_total"), fuzzer.bad)


# --- every parameter of every node, out of range and of the wrong type ------------------
NODES = {"plant": (plant_node.PlantNode, plant_node.PARAMETERS),
         "fault_injector": (fault_injector_node.FaultInjectorNode,
                            fault_injector_node.PARAMETERS),
         "recorder": (recorder_node.RecorderNode, recorder_node.PARAMETERS),
         **{kind: (lambda kind=kind, **kw: ControllerNode(kind, **kw),
                   registry.parameters(kind)) for kind in registry.BUILT_IN}}


def bad_values(param):
    """(label, value) pairs the parameter must refuse."""
    default = param.default
    # a whole number is a fault to a scenario parameter (the paper's numbers): not a string
    # at all is a double
    wrong_type = "text" if not isinstance(default, str) else 3.5 if param.parse else 3
    cases = [("wrong type", wrong_type)]
    if param.parse:
        cases.append(("not a scenario", "leak V1"))
    if isinstance(default, list):
        cases = [("wrong type", [2.5, 3.5] if param.parse else ["a", "b"])]
        if param.bounds:
            cases.append(("element out of range", [param.bounds[1] + 1]))
    elif param.choices:
        cases.append(("not a choice", "no_such_choice"))
    elif param.bounds:
        low, high = param.bounds
        step = 1 if isinstance(default, int) else 1e-3 * max(1.0, abs(high))
        cases += [("below range", low - step), ("above range", high + step)]
    return cases


CASES = [(node, param.name, label, value) for node, (_, table) in NODES.items()
         for param in table for label, value in bad_values(param)]


@pytest.mark.parametrize("node, name, label, value", CASES,
                         ids=[f"{n}-{p}-{lab}" for n, p, lab, _ in CASES])
def test_every_bad_parameter_value_is_refused_naming_it(session, tmp_path, node, name,
                                                         label, value):
    factory, _ = NODES[node]
    overrides = [Parameter(name, value=value)]
    if node == "recorder" and name != "bag":
        overrides.append(Parameter("bag", value=str(tmp_path / "bag")))
    with pytest.raises(ParameterError, match=f"'{name}'"):
        factory(context=session.context, parameter_overrides=overrides)


@pytest.mark.parametrize("executable, package, args", [
    ("plant", "c130_fuel_sim", ["-p", "rate:=fast"]),
    ("fault_injector", "c130_fuel_sim", ["-p", "detection_delay:=-1"]),
    ("recorder", "c130_bringup", ["-p", "compression:=gzip"]),
    ("online_rl", "c130_ftc_controllers", ["-p", "epsilon:=1.5"]),
    ("mpc", "c130_ftc_controllers", ["-p", "horizon:=[1,2]"]),
])
def test_a_bad_parameter_stops_the_process_cleanly(launch, executable, package, args):
    node = launch(package, executable, extra_args=["--ros-args", *args])
    assert wait_for(lambda: node.poll() is not None, 20.0)
    output = node.output()
    assert node.poll() == 2 and "Traceback" not in output and len(output.splitlines()) == 1


# --- dying nodes ------------------------------------------------------------------------
def _bringup(commands, tmp_path, domain_id):
    """One MPC trial of a T2 leak at a control period of a quarter (about 100 steps), so
    the steps after the kill's outlast the hop to the killer and its signal by a wide
    margin (at the paper's period 22 steps of about 2 ms are left: a CI run on a quiet
    machine once saw the trial end unkilled)."""
    bag = tmp_path / "run" / "bag"
    args = ["ros2", "run", "c130_bringup", "bringup", "--controller", "mpc", "--fault", "2",
            "--plant-dt", "0.25", "--bag", str(bag)]
    return commands(args, env={"ROS_DOMAIN_ID": str(domain_id)}), bag


def _pid_of(tmp_path, executable):
    def find():
        found = subprocess.run(["pgrep", "-f", f"lib/.*/{executable} .*{tmp_path}"],
                               capture_output=True, text=True).stdout.split()
        return int(found[0]) if found else None
    assert wait_for(lambda: find() is not None, 60.0), executable
    return find()


@pytest.mark.usefixtures("udp_only")
def test_killing_the_plant_under_bringup_restarts_it_and_runs_the_trial_again(
        tmp_path, domain_id, commands, session):
    found = []

    def plant():  # its process is there well before its trial: the graph comes up first
        if not found:
            found.append(_pid_of(tmp_path, "plant"))
        return found[0]
    killer = session.add(KillAtStep, pid=plant, trial=0, step=3)
    proc, bag = _bringup(commands, tmp_path, domain_id)
    plant()
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, out + err
    assert killer.killed_at is not None
    assert f"bringup: trial 0 ran again: plant exited with -{int(signal.SIGKILL)}" in err
    assert "trial 0: mpc, leak T2" in out and "missed deadlines 0, completed" in out
    from c130_bringup.bags.reader import Bag
    from c130_bringup.bags.trials import recorded_trials
    (trial,) = recorded_trials(Bag(bag))
    assert (trial.attempts, trial.ended["outcome"]) == (2, "completed")
    with Reader(bag) as reader:
        assert reader.message_count > 0
    assert wait_for(lambda: not processes_mentioning(str(tmp_path)), 10.0), \
        processes_mentioning(str(tmp_path))


# --- isolation --------------------------------------------------------------------------
#: The domain a user's shell has: what ros2_ws/setup.bash sets unless one was set (ROS's
#: own default is 0). Our tests and campaigns claim domains of their own (domains.POOL).
USERS_DOMAIN = int(os.environ.get("ROS_DOMAIN_ID", "0"))


@contextmanager
def users_domain_held(timeout: float = 600.0):
    """The user's domain, for this test alone on the machine (a parallel run of it waits):
    the domain locks' file for an id outside the pool, which only this test takes."""
    os.makedirs(domains.LOCK_DIR, exist_ok=True)
    with open(os.path.join(domains.LOCK_DIR, f"users-{USERS_DOMAIN}"), "w") as handle:
        assert wait_for(lambda: _try_lock(handle), timeout, interval=0.5)
        yield USERS_DOMAIN


def _try_lock(handle) -> bool:
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False


def test_a_campaign_never_crosses_a_users_nodes_on_the_default_domain(tmp_path, commands):
    """A user's graph on the domain their shell gives them runs a trial while a campaign,
    started from the same shell, runs beside it: neither sees the other's trials."""
    assert USERS_DOMAIN not in domains.POOL
    with users_domain_held() as domain, ros_session(domain) as users_session:
        env = {"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        users_nodes = [NodeProcess(package, executable, ros_args(params), env=env,
                                   log_path=str(tmp_path / f"{executable}.log")).start()
                       for package, executable, params in (
                           ("c130_fuel_sim", "plant", {"autostart": False}),
                           ("c130_fuel_sim", "fault_injector", {"fault": 4}))]
        try:
            users_session.add(Commander, policy=lambda measured, k: model.ACTIONS[0])
            users = users_session.add(TrialClient)
            users.wait_ready()
            assert wait_for(lambda: users.command_publishers() > 0, 20.0)
            config = tmp_path / "beside.yaml"
            config.write_text("trials: 10\nfaults: [1]\nfault_draw: sequential\n"
                              "conditions:\n  - {controller: mpc}\n")
            campaign = commands(["ros2", "run", "c130_bringup", "campaign", "--config",
                                 str(config), "--out", str(tmp_path / "out")])
            # the user's trial while the campaign's graph is up (its recorder writes)
            assert wait_for(lambda: any((tmp_path / "out").glob("*/bag/*.mcap"))
                            or campaign.poll() is not None, 120.0)
            ended = users.wait_trial_end(int(users.start_trial()["trial"]), 60.0)
            _, err = campaign.communicate(timeout=300)
            assert campaign.returncode == 0, err
        finally:
            for node in users_nodes:
                node.stop()
    assert (ended["trial"], ended["fault"], ended["outcome"]) == ("0", "4", "completed")
    assert {(e["run"], e["fault"]) for e in users.events} == {("", "4")}, \
        "the campaign's graph leaked in"
    np.testing.assert_array_equal(users.trial_levels(0), run_trial(
        FuelPlant(scenario=model.paper_scenario(4)), lambda measured, k: model.ACTIONS[0])
        ["true_levels"])
    from c130_bringup.bags.reader import Bag
    (bag,) = (tmp_path / "out").glob("*/bag")
    faults = [protocol.find_status(m.message, protocol.TRIAL_STATUS)["fault"]
              for m in Bag(bag).messages([protocol.TRIAL_EVENTS])]
    assert faults == ["1"] * 20  # ten trials, each started and ended: none of the user's


@pytest.mark.usefixtures("udp_only")
def test_a_recorder_killed_between_trials_goes_on_in_the_next_file_of_its_bag(tmp_path):
    from c130_bringup.bags.reader import Bag
    from c130_bringup.experiment.conditions import Condition
    from c130_bringup.graph.domains import claimed_domain_id
    from c130_bringup.graph.graph import Graph
    with claimed_domain_id() as domain_id, \
            Graph(Condition(0, "all_open", trials=3), tmp_path, domain_id, seed=0,
                  faults=[1], fault_draw="sequential") as graph:
        recorded = [graph.run_trial() for _ in range(2)]
        # the recorder rewrites metadata.yaml once a finished trial is flushed, and says
        # so on /diagnostics; killed once the graph has heard it (what the graph knows the
        # recorder wrote whole is what it does not run again)
        recorder = graph.nodes["recorder"].proc.pid
        assert wait_for(lambda: "message_count: 0" not in (graph.bag / "metadata.yaml")
                        .read_text() and _ended(graph.bag) == 2, 20.0)
        assert wait_for(lambda: graph.client.recorder_flushed_ns(recorder) >= graph.ends[1],
                        20.0)
        graph.nodes["recorder"].proc.send_signal(signal.SIGKILL)
        graph.nodes["recorder"].proc.wait()
        recorded.append(graph.run_trial())
        graph.settle()
    assert [r.outcome for r in recorded] == ["completed"] * 3
    # both trials were whole in the file: none runs again
    assert (graph.reruns, dict(graph.restarts), graph.died) == ([], {"recorder": 1}, {})
    bag = Bag(graph.bag)
    messages = sum(1 for _ in bag.raw_messages())
    assert _ended(graph.bag) == 3 and bag.complete  # the dead recorder's file made whole
    assert [path.name for path in bag.paths] == ["bag_0.mcap", "bag_1.mcap"]
    with Reader(graph.bag) as reader:
        assert reader.message_count == messages


def _ended(bag):
    from c130_bringup.bags.reader import Bag
    from c130_bringup.bags.trials import recorded_trials
    return sum(trial.ended is not None for trial in recorded_trials(Bag(bag)))


# --- long runs --------------------------------------------------------------------------
def test_a_short_realtime_soak_loses_no_trial_and_records_none_twice():
    """bench/soak.py's realtime mode, its trials for 12 s once the graph is up
    (docs/robustness.md has a 10-minute run)."""
    import json
    import sys
    from pathlib import Path
    soak = Path(__file__).resolve().parents[1] / "bench" / "soak.py"
    result = processes.run([sys.executable, str(soak), "--realtime", "--rate", "20",
                            "--minutes", "0.2"], 300)
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout.strip().splitlines()[-1])
    assert figures["mode"] == "realtime" and figures["trials"] >= 3, figures
    assert (figures["lost"], figures["duplicated"], figures["failed"]) == (0, 0, 0), figures
    assert figures["in_bag"] == figures["trials"] and figures["steps"] > 20 * figures["trials"]
    assert len(figures["rss_kib"]) >= 2 and set(figures["rss_growth_kib_per_10_minutes"]) == \
        {"recorder", "plant", "fault_injector", "controller"}
