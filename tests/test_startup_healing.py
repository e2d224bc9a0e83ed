"""A graph heals while it starts too: a node killed 0.3 s after its process appeared (long
before the graph is up) is started again, and the condition runs every trial as if
nothing had happened; one that dies at every start fails its condition with its name and
its log's last lines."""
from __future__ import annotations

import signal
import threading
import time

import numpy as np
import pytest

from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.campaign.in_process import simulate_trial
from c130_bringup.experiment.conditions import Condition
from c130_bringup.graph.domains import claimed_domain_id
from c130_bringup.graph.graph import Graph
from c130_bringup.graph.processes import wait_for
from c130_bringup.graph.roles import MAX_DEATHS, GraphFailed
from c130_fuel_sim import protocol

#: Every test here kills nodes and counts the restarts exactly: over UDP alone (conftest).
pytestmark = pytest.mark.usefixtures("udp_only")

MPC = Condition(0, "mpc", trials=3)
#: The nodes the issue killed by hand, each 0.3 s after its process appeared.
KILLED = ("recorder", "plant", "controller", "fault_injector")


def kill_once_started(graph: Graph, role: str, after: float, killed: list) -> None:
    """SIGKILL ``role``'s first process ``after`` seconds after it was started; ``killed``
    says whether the graph was still starting then."""
    assert wait_for(lambda: role in graph.nodes, 30.0)
    time.sleep(after)
    killed.append(not graph.up)
    graph.nodes[role].proc.send_signal(signal.SIGKILL)


@pytest.mark.parametrize("role", KILLED)
def test_a_node_killed_while_its_graph_starts_is_started_again(tmp_path, role):
    with claimed_domain_id() as domain_id:
        graph = Graph(MPC, tmp_path, domain_id, seed=0, faults=[1, 2, 3],
                      fault_draw="sequential")
        killed: list[bool] = []
        killer = threading.Thread(target=kill_once_started, args=(graph, role, 0.3, killed))
        killer.start()
        with graph:
            killer.join()
            results = [graph.run_trial() for _ in range(MPC.trials)]
            graph.settle()
    assert killed == [True], "the kill came after the graph was up"
    assert (dict(graph.restarts), graph.reruns, graph.died) == ({role: 1}, [], {})
    assert [(r.trial, r.outcome, r.attempts) for r in results] == \
        [(n, "completed", 1) for n in range(MPC.trials)]
    trials = recorded_trials(Bag(graph.bag))
    assert [(t.number, t.ended["outcome"], t.ended_count) for t in trials] == \
        [(n, "completed", 1) for n in range(MPC.trials)]
    for trial in trials:  # the undisturbed trials, value for value
        expected = simulate_trial(MPC, trial.scenario, int(trial.started["seed"]), 0)
        np.testing.assert_array_equal(trial.true_levels, expected.true_levels)


def test_a_node_that_dies_at_every_start_fails_its_condition_naming_it(tmp_path):
    """A controller whose parameter is refused at start-up exits 2 every time: the graph
    gives up after ``MAX_DEATHS`` starts and says which node and what its log said."""
    broken = Condition(0, "mpc", trials=1, params=(("horizon", 1),))
    with claimed_domain_id() as domain_id:
        graph = Graph(broken, tmp_path, domain_id, seed=0, faults=[1], fault_draw="sequential")
        graph.params["controller"].write_text(
            graph.params["controller"].read_text().replace("horizon: 1", "horizon: 0"))
        with pytest.raises(GraphFailed, match=rf"controller died {MAX_DEATHS} times .*"
                           r"its log ends: .*horizon"):
            graph.__enter__()
    assert graph.launcher.starts["controller"] == MAX_DEATHS


def test_a_replacement_recorder_records_each_announcement_once(tmp_path):
    """The announcements' writers keep a history, which a recorder that replaces a dead one
    gets again: it leaves out what its bag holds already, so every trial's announcements
    are in the bag once."""
    condition = Condition(0, "all_open", trials=4)
    with claimed_domain_id() as domain_id, \
            Graph(condition, tmp_path, domain_id, seed=0, faults=[1, 2],
                  fault_draw="sequential") as graph:
        results = [graph.run_trial() for _ in range(2)]
        recorder = graph.nodes["recorder"].proc.pid
        assert wait_for(lambda: graph.client.recorder_flushed_ns(recorder) >= graph.ends[1],
                        20.0)
        graph.nodes["recorder"].proc.send_signal(signal.SIGKILL)
        graph.nodes["recorder"].proc.wait()
        results += [graph.run_trial() for _ in range(2)]
        graph.settle()
    assert dict(graph.restarts) == {"recorder": 1} and graph.reruns == []
    bag = Bag(graph.bag)
    assert len(bag.paths) == 2
    for topic in (protocol.LEAK, protocol.DIAGNOSIS):
        ids = [int(protocol.find_status(m.message, status)["scenario_id"])
               for m in bag.messages([topic])
               for status in (protocol.LEAK_STATUS if topic == protocol.LEAK
                              else protocol.DIAGNOSIS_STATUS,)]
        assert sorted(ids) == [int(t.started["scenario_id"]) for t in recorded_trials(bag)]
