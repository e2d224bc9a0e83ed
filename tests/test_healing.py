"""Graphs that heal: any node of a condition's graph killed mid-trial is started again, the
trial runs again with the same result, and every trial is in the bag once; a node that
dies again and again fails its condition; a campaign under random kills of every kind of
node equals its undisturbed run (bench/chaos.py). docs/robustness.md has the rows."""
from __future__ import annotations

import dataclasses
import json
import signal
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.campaign.in_process import predicted, prognoser_of, simulate_trial
from c130_bringup.experiment.conditions import Condition
from c130_bringup.graph import graph as graph_module, processes
from c130_bringup.graph.domains import claimed_domain_id
from c130_bringup.graph.graph import Graph
from c130_bringup.graph.processes import wait_for
from c130_bringup.graph.roles import MAX_DEATHS, ROLES, GraphFailed
from c130_fuel_sim import faults
from graph_helpers import KillAtStep

#: Every test here kills nodes and counts the restarts exactly: over UDP alone (conftest).
pytestmark = pytest.mark.usefixtures("udp_only")

CHAOS = Path(__file__).resolve().parents[1] / "bench" / "chaos.py"
#: Every kind of node: MPC (horizon 2, a few ms a step) on the estimator's estimates, told
#: the fault by the diagnoser, its trials predicted by the prognoser.
EVERY_KIND = Condition(0, "mpc", params=(("horizon", 2),), trials=3, estimator="kalman",
                       diagnosis="diagnoser", prognoser="ours")
#: EVERY_KIND at a plant step of a half, about 56 steps a trial: a kill at step 3 lands
#: mid-trial however late the killer's callback runs (at the paper's step 26 steps were
#: left, a fraction of a second, and a late kill broke the exact reruns once).
KILLED_MID_TRIAL = dataclasses.replace(EVERY_KIND, dt=0.5)
#: The roles a trial does not wait for (they answer no command).
NOT_WAITED_FOR = ("prognoser",)


@pytest.mark.parametrize("role", ROLES)
def test_a_node_killed_mid_trial_is_started_again_and_the_trial_runs_again(tmp_path, role):
    with claimed_domain_id() as domain_id, \
            Graph(KILLED_MID_TRIAL, tmp_path, domain_id, seed=0, faults=[1, 2, 3],
                  fault_draw="sequential") as graph:
        killer = graph.session.add(KillAtStep, pid=lambda: graph.nodes[role].proc.pid,
                                   trial=1, step=3)
        assert wait_for(lambda: killer.sub.get_publisher_count() > 0, 30.0)
        results = [graph.run_trial()]
        graph.settle()  # trial 0 whole in the bag: a recorder's death loses trial 1 alone
        results += [graph.run_trial() for _ in range(2)]
        graph.settle()
    assert killer.killed_at is not None
    rerun = [{"trial": 1, "attempt": 2, "why": f"{role} exited with -{int(signal.SIGKILL)}"}]
    # The trial waits for every node but the prognoser, which answers no command: a kill
    # of it can land after the trial's last step, when the trial needs no rerun (its
    # prognoses, checked below, are whole either way).
    assert graph.reruns == rerun or role in NOT_WAITED_FOR and graph.reruns == []
    assert (dict(graph.restarts), graph.died) == ({role: 1}, {})
    assert [(r.trial, r.outcome, r.missed_deadlines, r.attempts) for r in results] == \
        [(0, "completed", 0, 1), (1, "completed", 0, 1 + len(graph.reruns)),
         (2, "completed", 0, 1)]
    bag = Bag(graph.bag)
    trials = recorded_trials(bag)
    assert [(t.number, t.ended["outcome"], t.ended_count) for t in trials] == \
        [(n, "completed", 1) for n in range(3)]
    prognoser = prognoser_of(KILLED_MID_TRIAL, 0)
    for result, trial in zip(results, trials):  # the same as undisturbed, value for value
        seed = int(trial.started["seed"])
        expected = simulate_trial(KILLED_MID_TRIAL, trial.scenario, seed, 0)
        np.testing.assert_array_equal(trial.true_levels, expected.true_levels)
        assert result.max_imbalance == float(trial.ended["max_imbalance"])
        foreseen = predicted(KILLED_MID_TRIAL, prognoser, faults.parse(trial.scenario), expected, seed)
        np.testing.assert_array_equal(trial.prognoses[:, 1:-1],
                                      [p.channels()[:-1] for p in foreseen])
    assert [p.name for p in bag.paths] == \
        (["bag_0.mcap", "bag_1.mcap"] if role == "recorder" else ["bag_0.mcap"])
    with Reader(graph.bag) as reader:  # read back whole by rosbags too
        assert Counter(c.topic for c, _, _ in reader.messages()) == \
            Counter(m.topic for m in bag.raw_messages())


def test_a_node_that_dies_again_and_again_fails_the_condition_with_its_logs_last_lines(
        tmp_path):
    with claimed_domain_id() as domain_id, \
            Graph(Condition(0, "all_open", trials=2), tmp_path, domain_id, seed=0,
                  faults=[1], fault_draw="sequential") as graph:
        graph.run_trial()
        for death in range(1, MAX_DEATHS + 1):
            injector = graph.nodes["fault_injector"]
            # killed once it has logged its scenario, which its last lines are to show
            assert wait_for(lambda injector=injector: "scenario" in injector.output(), 30.0)
            injector.proc.send_signal(signal.SIGKILL)
            injector.proc.wait()
            if death < MAX_DEATHS:
                assert graph.heal() == [f"fault_injector exited with -{int(signal.SIGKILL)}"]
        with pytest.raises(GraphFailed, match=rf"fault_injector died {MAX_DEATHS} times in "
                           r"this condition \(exit -9\); its log ends: .*scenario \d+: "):
            graph.run_trial()


def test_a_recorder_that_stalls_is_killed_and_replaced_and_the_trials_it_lost_run_again(
        tmp_path, monkeypatch):
    """A recorder alive but writing nothing (stopped here by SIGSTOP; seen in CI as a reader
    that received nothing more after another node was SIGKILLed) is taken for dead once it
    has written no trial whole in ``RECORDER_STALL_S``: the bag is whole all the same."""
    monkeypatch.setattr(graph_module, "RECORDER_STALL_S", 2.0)
    condition = Condition(0, "all_open", trials=2)
    with claimed_domain_id() as domain_id, \
            Graph(condition, tmp_path, domain_id, seed=0, faults=[1, 2],
                  fault_draw="sequential") as graph:
        graph.run_trial()
        graph.settle()
        graph.nodes["recorder"].proc.send_signal(signal.SIGSTOP)
        graph.run_trial()
        graph.settle()
    assert graph.reruns == [{"trial": 1, "attempt": 2, "why": "recorder stalled (wrote no "
                             "trial whole in 2 s) and was killed"}]
    assert (dict(graph.restarts), graph.died) == ({"recorder": 1}, {})
    trials = recorded_trials(Bag(graph.bag))
    assert [(t.number, t.ended["outcome"], t.ended_count) for t in trials] == \
        [(0, "completed", 1), (1, "completed", 1)]
    for trial in trials:
        expected = simulate_trial(condition, trial.scenario, int(trial.started["seed"]), 0)
        np.testing.assert_array_equal(trial.true_levels, expected.true_levels)


def test_a_campaign_under_random_kills_of_every_kind_of_node_and_one_at_its_start_equals_its_undisturbed_run(
        tmp_path):
    result = processes.run([sys.executable, str(CHAOS), "--out", str(tmp_path), "--trials",
                            "7", "--every", "2", "--seed", "3", "--at-start"], 1500)
    figures = json.loads(result.stdout.strip().splitlines()[-1])
    assert figures["kills"] == {role: 1 for role in ROLES}, result.stdout + result.stderr
    (at_start,) = figures["killed_at_start"]  # one node while the first graph started
    assert figures["complete"] and figures["equal"] and figures["rows"] == 14, \
        json.dumps(figures)  # whole: the rows that differ
    # each kill of a node the trials wait for cut a trial short (or left one unwritten): it
    # ran again, and condition.json says so; the graph started each killed node again, the
    # one killed at the start before any trial (a start-up's kill reruns nothing)
    assert len(figures["reruns"]) >= len(ROLES) - len(NOT_WAITED_FOR), figures["reruns"]
    assert Counter(role for restarts in figures["restarts"] for role, n in restarts.items()
                   for _ in range(n)) == Counter(ROLES) + Counter([at_start])
