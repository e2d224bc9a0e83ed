"""Every controller node closing the loop with the plant node over DDS."""
from __future__ import annotations

import signal

import numpy as np
import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from c130_bringup.graph.processes import wait_for
from c130_bringup.graph.trial_client import TrialClient
from c130_fuel_sim import contract, model, protocol
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import simulate
from graph_helpers import Collector

ALL_FAULTS = list(range(7))


def start_plant(launch, session, **plant):
    launch("c130_fuel_sim", "plant", {"autostart": False, "command_timeout": 10.0, **plant})
    launch("c130_fuel_sim", "fault_injector", {"draw": "sequential", "faults": ALL_FAULTS})
    client = session.add(TrialClient)
    client.wait_ready()
    return client


def in_process(kind, fault, plant_seed):
    return simulate(registry.build(kind), model.paper_scenario(fault), plant_seed=plant_seed).true_levels


def launch_controller(launch, client, collector, kind, params=None):
    """Start a controller node and wait until the collector has matched its command and
    decision publishers, and its writers have matched every reader of those topics (it
    says so on /diagnostics): the plant's command reader is volatile, so a command sent
    before the writer's side of the match is lost, and the plant waits out its timeout
    (seen in CI: a missed deadline at a trial's first step)."""
    before = dict(collector.matched)
    node = launch("c130_ftc_controllers", kind, params)
    topics = (protocol.VALVE_CMD, protocol.DECISIONS)
    assert wait_for(lambda: all(collector.matched[t] > before[t] for t in topics), 20.0), kind
    readers = [len(client.get_subscriptions_info_by_topic(t)) for t in topics]
    assert wait_for(lambda: all(n >= want for n, want in
                                zip(client.controller_readers(node.proc.pid), readers)),
                    20.0), (kind, client.controller_readers(node.proc.pid), readers)
    return node


def decisions_of(collector, kind):
    return [m for m in collector.messages[protocol.DECISIONS] if m.header.frame_id == kind]


@pytest.mark.parametrize("kind", sorted(registry.BUILT_IN))
def test_each_controller_closes_the_loop_for_every_fault(launch, session, kind):
    client = start_plant(launch, session)
    collector = session.add(Collector, durable=True)
    launch_controller(launch, client, collector, kind)
    for fault in ALL_FAULTS:
        trial = int(client.start_trial()["trial"])
        ended = client.wait_trial_end(trial, timeout=60.0)
        assert (ended["outcome"], ended["fault"], ended["missed_deadlines"]) == \
            ("completed", str(fault), "0"), ended
        # the same controller, seeds and fault in-process: the same trajectory, exactly
        np.testing.assert_array_equal(client.trial_levels(trial),
                                      in_process(kind, fault, int(ended["seed"])))
    assert wait_for(lambda: len(decisions_of(collector, kind))
                    == len(collector.messages[protocol.VALVE_CMD]), 10.0), \
        (len(decisions_of(collector, kind)), len(collector.messages[protocol.VALVE_CMD]))
    spent = decisions_of(collector, kind)
    assert all(list(m.name) == list(protocol.DECISION_CHANNELS) for m in spent)
    if kind == "mpc":
        assert {m.position[2] for m in spent} == {64.0}
    assert all(m.position[1] >= 0 for m in spent)


def test_a_slow_controller_never_blocks_the_plant_in_lockstep(launch, session):
    client = start_plant(launch, session, command_timeout=0.02)
    launch_controller(launch, client, session.add(Collector), "mpc", {"horizon": 3})
    trial = int(client.start_trial()["trial"])
    ended = client.wait_trial_end(trial, timeout=120.0)
    assert ended["outcome"] == "completed" and int(ended["missed_deadlines"]) > 0


def test_in_realtime_a_slow_controller_answers_the_newest_measurement(launch, session):
    # 100 steps a second: a step every 10 ms, under the 17-106 ms of an N = 3 decision
    client = start_plant(launch, session, mode="realtime", rate=100.0)
    collector = session.add(Collector, durable=True)
    launch_controller(launch, client, collector, "mpc", {"horizon": 3})
    # A realtime plant waits for nobody: the controller's readers must be in the graph
    # first (a diagnosis it got only after this 0.3 s trial would leave it nothing to answer)
    assert wait_for(lambda: all(any(info.node_name == "mpc" for info in
                                    client.get_subscriptions_info_by_topic(topic))
                                for topic in (protocol.LEVELS, protocol.DIAGNOSIS,
                                              protocol.TRIAL_EVENTS)), 20.0)
    trial = int(client.start_trial()["trial"])
    ended = client.wait_trial_end(trial, timeout=120.0)
    assert ended["outcome"] == "completed"
    assert wait_for(lambda: len(decisions_of(collector, "mpc")) >= 1, 10.0)
    answered = [protocol.stamp_ns(m.header.stamp) for m in decisions_of(collector, "mpc")]
    assert answered == sorted(set(answered)), "a measurement was answered twice or out of order"
    assert len(answered) < int(ended["steps"]), "nothing was dropped: the controller is not slow"
    assert int(ended["rejected_commands"]) == 0


def test_a_controller_started_before_the_plant_picks_up(launch, session):
    """The controller is up (its command publisher and reset service are in the graph)
    while no plant is; the plant comes after it, and its trials are the controller's
    decisions, to the bit, from the first step on."""
    probe = session.add(Node, node_name="probe")
    controller = launch("c130_ftc_controllers", "online_rl")
    reset = probe.create_client(Trigger, "/online_rl/reset")
    assert reset.wait_for_service(timeout_sec=20.0), "the controller did not come up"
    assert wait_for(lambda: any(info.node_name == "online_rl" for info in
                                probe.get_publishers_info_by_topic(protocol.VALVE_CMD)), 20.0)
    assert not probe.get_publishers_info_by_topic(protocol.LEVELS), "a plant came first"
    client = start_plant(launch, session)
    # its command writer has matched the plant's reader: no first command is lost
    assert wait_for(lambda: client.controller_readers(controller.proc.pid)[0] >= 1, 20.0)
    for fault in ALL_FAULTS[:2]:
        trial = int(client.start_trial()["trial"])
        ended = client.wait_trial_end(trial, timeout=60.0)
        assert (ended["outcome"], ended["fault"], ended["missed_deadlines"]) == \
            ("completed", str(fault), "0"), ended
        np.testing.assert_array_equal(client.trial_levels(trial),
                                      in_process("online_rl", fault, int(ended["seed"])))


def test_a_controller_restarted_mid_trial_picks_up_where_the_plant_is(launch, session):
    client = start_plant(launch, session, command_timeout=5.0)
    collector = session.add(Collector, durable=True)
    slow = launch_controller(launch, client, collector, "mpc", {"horizon": 3})
    killed = []

    def kill_at_first_command(msg):  # mid-decision on step 1, whatever the load
        if not killed:
            killed.append(slow.proc.send_signal(signal.SIGKILL))
    killer = session.add(Node, node_name="killer").create_subscription(
        JointState, protocol.VALVE_CMD, kill_at_first_command, contract.COMPLETE_QOS)
    assert wait_for(lambda: killer.get_publisher_count() > 0, 20.0)
    trial = int(client.start_trial()["trial"])
    assert wait_for(lambda: bool(killed), 60.0)
    slow.proc.wait()
    launch_controller(launch, client, collector, "all_open")
    ended = client.wait_trial_end(trial, timeout=60.0)
    steps = int(ended["steps"])
    assert ended["outcome"] == "completed" and int(ended["missed_deadlines"]) <= 1
    valves = collector.messages[protocol.VALVES]
    assert wait_for(lambda: len(valves) == steps + 1, 10.0)
    # The killed controller answered a step or more (how many depends on when the kill
    # landed), the plant held the valves once, and from then on every step is the
    # replacement's: it answered the plant's current step, not the trial from step 0.
    took_over = next(k for k, m in enumerate(valves) if list(m.position) == [1.0] * 6)
    assert took_over < steps // 2
    assert all(list(m.position) == [1.0] * 6 for m in valves[took_over:])
    replacement = [m for m in collector.messages[protocol.VALVE_CMD]
                   if m.header.frame_id == "all_open"]
    assert len(replacement) >= steps - took_over, "the restarted controller fell behind"


def test_an_invalid_controller_parameter_stops_the_node_with_its_name(launch):
    for kind, args, name in (("mpc", ["-p", "density:=0.0"], "density"),
                             ("online_rl", ["-p", "depth:=3"], "lookahead"),
                             ("online_rl", ["-p", "on_new_fault:=forget"], "on_new_fault"),
                             ("random", ["-p", "horizon:=2"], "horizon")):
        node = launch("c130_ftc_controllers", kind, extra_args=["--ros-args", *args])
        assert wait_for(lambda node=node: node.poll() is not None, 20.0), kind
        assert node.poll() == 2 and name in node.output() and "Traceback" not in node.output()
