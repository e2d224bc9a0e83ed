"""The plant and the fault injector as real processes, driven over DDS from the test."""
from __future__ import annotations

import numpy as np
import pytest
from rclpy.qos import ReliabilityPolicy

from c130_bringup.graph.processes import wait_for
from c130_bringup.graph.trial_client import TrialClient
from c130_fuel_sim import contract, metrics, model, protocol
from c130_fuel_sim.plant import FuelPlant, NoiseSpec, run_trial
from graph_helpers import Collector, Commander, Publisher

OPEN = np.ones(6)
CLOSED = np.zeros(6)


def varied_policy(measured, k):
    """Valve choices that change every step and depend on the measured (noisy) levels."""
    return model.ACTIONS[(37 * k + int(measured.sum())) % 64]


def distinct_policy(measured, k):
    """A configuration of its own at every step (never all closed), so a step the plant
    held on the valves of the step before shows in what it applied."""
    return model.ACTIONS[1 + k]


def applied_valves(client, collector, trial, steps):
    """The valves the plant applied at each step of ``trial``, as its /fuel/valves says
    (the message of state k + 1 carries the configuration of step k)."""
    assert wait_for(lambda: sum(protocol.trial_of(m) == ("", trial)
                                for m in collector.messages[protocol.VALVES]) == steps + 1,
                    10.0)
    messages = sorted((m for m in collector.messages[protocol.VALVES]
                       if protocol.trial_of(m) == ("", trial)),
                      key=lambda m: protocol.stamp_ns(m.header.stamp))
    return np.array([list(m.position) for m in messages[1:]])


def replayed(fault, applied):
    """The noiseless trial that applies ``applied`` step by step."""
    return run_trial(FuelPlant(scenario=model.paper_scenario(fault)),
                     lambda measured, k: applied[k])["true_levels"]


def start_graph(launch, session, plant_params, fault, **commander):
    launch("c130_fuel_sim", "plant", {"autostart": False, **plant_params})
    launch("c130_fuel_sim", "fault_injector", {"fault": fault})
    node = session.add(Commander, **commander) if commander else session.add(Publisher)
    client = session.add(TrialClient)
    client.wait_ready()
    assert wait_for(lambda: node.sub.get_publisher_count() and node.pub.get_subscription_count(),
                    10.0)
    return client, node


@pytest.mark.parametrize("noise_mode", ["sensor", "process"])
def test_lockstep_true_levels_equal_the_models_prediction(launch, session, noise_mode):
    sigma, seed, fault = 0.05, 11, 2
    client, _ = start_graph(launch, session, {"seed": seed, "noise_sigma": sigma,
                                              "noise_mode": noise_mode, "command_timeout": 10.0},
                            fault, policy=varied_policy)
    trial = int(client.start_trial()["trial"])
    ended = client.wait_trial_end(trial, timeout=60.0)

    expected = run_trial(FuelPlant(noise=NoiseSpec(sigma, noise_mode), scenario=model.paper_scenario(fault),
                                   seed=seed), varied_policy)["true_levels"]
    np.testing.assert_array_equal(client.trial_levels(trial), expected)
    assert (ended["outcome"], ended["missed_deadlines"], ended["rejected_commands"]) == \
        ("completed", "0", "0")
    assert (ended["fault"], ended["seed"], ended["noise_mode"]) == (str(fault), str(seed),
                                                                   noise_mode)
    assert int(ended["steps"]) == len(expected) - 1
    found = metrics.trial_metrics(expected)  # what a campaign reads from the end event
    assert (float(ended["max_imbalance"]), float(ended["total_imbalance"])) == \
        (found["max_imbalance"], found["total_imbalance"])


def rejected(client, reason):
    return int(client.diagnostics.get(f"rejected_{reason}", 0))


def test_malformed_commands_are_rejected_counted_and_never_applied(launch, session):
    client, publisher = start_graph(launch, session, {"command_timeout": 60.0}, fault=1)
    client.start_trial()
    assert wait_for(lambda: len(publisher.levels) == 1, 10.0)
    stamp0 = publisher.levels[0].header.stamp

    def send(names=model.VALVES, positions=OPEN, stamp=stamp0):
        publisher.pub.publish(contract.channels_msg(stamp, names, positions))

    send(names=("V1", "V2", "VLA", "VRA", "V3", "V9"))
    send(names=model.VALVES[:4], positions=OPEN[:4])
    send(positions=[1, 0, float("nan"), 0, 0, 1])
    send(positions=[1, 0, float("inf"), 0, 0, 1])
    send(positions=[1, 0, 0.5, 0, 0, 1])
    send(stamp=contract.sim_time(5, 1.0))
    assert wait_for(lambda: int(client.diagnostics.get("rejected_total", 0)) == 6, 10.0)
    assert {reason: rejected(client, reason) for reason in
            ("names", "non_finite", "not_binary", "future_stamp")} == \
        {"names": 2, "non_finite": 2, "not_binary": 1, "future_stamp": 1}
    assert len(client.true_levels) == 1, "a rejected command moved the plant"

    send()  # the valid answer to step 0
    assert wait_for(lambda: len(client.true_levels) == 2, 10.0)
    send()  # answers step 0 again: stale now
    assert wait_for(lambda: rejected(client, "stale_stamp") == 1, 10.0)
    levels = client.trial_levels(0)
    np.testing.assert_array_equal(levels[1], model.step(levels[0], OPEN, model.paper_scenario(1).effects()))
    assert len(client.true_levels) == 2


def test_a_missed_deadline_holds_the_valves(launch, session):
    """Step 1 goes unanswered; on a loaded machine a late answer may miss its deadline
    too. Whichever steps were missed, each held the valves of the step before, the count
    says how many, and the trajectory is the one those applied valves make."""
    collector = session.add(Collector, topics=(protocol.VALVES,), durable=True)
    client, commander = start_graph(launch, session, {"command_timeout": 0.3}, fault=3,
                                    policy=distinct_policy, skip=(1,))
    trial = int(client.start_trial()["trial"])
    ended = client.wait_trial_end(trial, timeout=60.0)
    steps = int(ended["steps"])
    applied = applied_valves(client, collector, trial, steps)

    held = [k for k in range(steps) if not np.array_equal(applied[k], distinct_policy(None, k))]
    assert 1 in held
    for k in held:
        np.testing.assert_array_equal(applied[k], applied[k - 1] if k else CLOSED)
    assert int(ended["missed_deadlines"]) == len(held)
    assert wait_for(lambda: int(client.diagnostics.get("missed_deadlines", -1)) == len(held),
                    10.0), (client.diagnostics, held)
    np.testing.assert_array_equal(client.trial_levels(trial), replayed(3, applied))


def test_an_answer_to_the_previous_trials_final_state_is_late_not_bad_input(launch, session):
    """A controller that saw a trial's final state before its end event answers it; when the
    answer comes after the next trial has started it is counted as ignored after the end
    (a trial's rejected commands say what was wrong with the input, and this was not)."""
    client, publisher = start_graph(launch, session, {"command_timeout": 60.0}, fault=1)
    client.start_trial()
    assert wait_for(lambda: len(publisher.levels) == 1, 10.0)
    final_of_trial_0 = publisher.levels[0].header.stamp  # trial 0 ends (aborted) on it
    client.start_trial()
    assert wait_for(lambda: len(publisher.levels) == 2, 10.0)
    publisher.pub.publish(contract.channels_msg(final_of_trial_0, model.VALVES, OPEN))
    # then the answer to trial 1's first step (in order after it): it steps the plant
    publisher.pub.publish(contract.channels_msg(publisher.levels[1].header.stamp,
                                                model.VALVES, CLOSED))
    assert wait_for(lambda: len(client.trial_levels(1)) == 2, 10.0)
    levels = client.trial_levels(1)
    np.testing.assert_array_equal(levels[1], model.step(levels[0], CLOSED,
                                                        model.paper_scenario(1).effects()))
    client.start_trial()  # ends trial 1, whose end event counts its rejected commands
    assert wait_for(lambda: client.event(protocol.TRIAL_ENDED, 1) is not None, 10.0)
    assert client.event(protocol.TRIAL_ENDED, 1)["rejected_commands"] == "0"


def test_reset_starts_a_new_trial_with_the_next_seed_and_scenario(launch, session):
    faults, seed = [1, 2, 3, 4, 5, 6], 5
    launch("c130_fuel_sim", "plant", {"autostart": False, "seed": 40, "command_timeout": 60.0})
    launch("c130_fuel_sim", "fault_injector", {"draw": "random", "faults": faults, "seed": seed})
    client = session.add(TrialClient)
    client.wait_ready()
    rng = np.random.default_rng(seed)
    draws = [int(rng.choice(faults)) for _ in range(2)]  # the first is drawn at start-up

    first = client.start_trial()
    assert wait_for(lambda: len(client.trial_levels(0)) == 1, 10.0)
    second = client.start_trial()
    aborted = client.event(protocol.TRIAL_ENDED, 0)
    assert (first["trial"], first["seed"], first["fault"]) == ("0", "40", str(draws[0]))
    assert (second["trial"], second["seed"], second["fault"]) == ("1", "41", str(draws[1]))
    assert aborted["outcome"] == "aborted" and aborted["steps"] == "0"
    assert int(second["stamp_ns"]) > int(aborted["stamp_ns"]), "sim time must never go back"
    assert wait_for(lambda: len(client.trial_levels(1)) == 1, 10.0)
    np.testing.assert_array_equal(client.trial_levels(1)[0], model.initial_levels())


STALE = model.ACTIONS[63]  # all open: never one of distinct_policy's configurations


class StaleAfterFive(Commander):
    """Answers as a Commander does; right after its answer to measurement 5 it answers
    measurement 4 again, with STALE: older than its last command, which realtime refuses."""

    def _on_levels(self, msg):
        super()._on_levels(msg)
        if len(self.seen) == 6:
            self.pub.publish(contract.valves_msg(contract.time_of(self.seen[4][0]), STALE,
                                                 "test_commander"))


def test_realtime_mode_steps_on_its_own_with_the_latest_command(launch, session):
    """Each tick applies the command that answers its own step; a tick that came before
    that command (a late answer, the unanswered step 3) is a missed deadline, and holds
    the newest command accepted by then (closed before any); a command older than the
    last accepted is refused. Which steps miss depends on the timing, but the plant
    counts them: what it applied is on /fuel/valves, and every assertion is about that."""
    collector = session.add(Collector, topics=(protocol.VALVES,), durable=True)
    launch("c130_fuel_sim", "plant", {"autostart": False, "mode": "realtime", "rate": 10.0})
    launch("c130_fuel_sim", "fault_injector", {"fault": 6})
    commander = session.add(StaleAfterFive, policy=distinct_policy, skip=(3,))
    client = session.add(TrialClient)
    client.wait_ready()
    assert wait_for(lambda: commander.sub.get_publisher_count()
                    and commander.pub.get_subscription_count(), 10.0)
    trial = int(client.start_trial()["trial"])
    ended = client.wait_trial_end(trial, timeout=30.0)
    assert (ended["mode"], ended["outcome"]) == ("realtime", "completed")
    steps = int(ended["steps"])
    applied = applied_valves(client, collector, trial, steps)

    # the step each tick's valves answered (-1: closed, nothing accepted yet)
    answered = []
    for k in range(steps):
        found = [j for j in range(k + 1) if j != 3
                 and np.array_equal(applied[k], distinct_policy(None, j))]
        assert found or np.array_equal(applied[k], CLOSED), (k, applied[k])
        answered.append(found[0] if found else -1)
    missed = [k for k in range(steps) if answered[k] != k]
    assert 3 in missed
    # a plant that keeps the first command, or always lags a step, applies no step's own
    # answer (at 10 Hz the commander's answers take milliseconds)
    assert len(missed) < steps, answered
    assert int(ended["missed_deadlines"]) == len(missed), (missed, answered)
    assert answered == sorted(answered), answered  # never an older command than before
    assert not any(np.array_equal(valves, STALE) for valves in applied)
    assert int(ended["rejected_commands"]) == 1
    assert wait_for(lambda: rejected(client, "stale_stamp") == 1, 10.0), client.diagnostics
    np.testing.assert_array_equal(client.trial_levels(trial), replayed(6, applied))
    assert steps == len(client.trial_levels(trial)) - 1


@pytest.mark.parametrize("executable, args, names", [
    ("plant", ["-p", "noise_sigma:=-0.1"], "noise_sigma"),
    ("plant", ["-p", "mode:=fast"], "mode"),
    ("plant", ["-p", "command_timeout:=0.0"], "command_timeout"),
    ("plant", ["-p", "seed:=1.5"], "seed"),
    ("plant", ["-p", "noise_mod:=sensor"], "noise_mod"),
    ("fault_injector", ["-p", "fault:=7"], "fault"),
    ("fault_injector", ["-p", "fault:=valve_stuck_open V1 ramp=5"], "fault"),
    ("fault_injector", ["-p", "faults:=[1,9]"], "faults"),
    ("fault_injector", ["-p", "leak_constant:=0.0"], "leak_constant"),
])
def test_an_invalid_parameter_stops_the_node_with_its_name(launch, executable, args, names):
    node = launch("c130_fuel_sim", executable, extra_args=["--ros-args", *args])
    assert wait_for(lambda: node.poll() is not None, 20.0), "the node kept running"
    output = node.output()
    assert node.poll() == 2
    assert f"parameter '{names}'" in output and "Traceback" not in output
    assert len(output.strip().splitlines()) == 1, output


def test_an_invalid_value_in_a_params_file_stops_the_node(launch, tmp_path):
    params = tmp_path / "plant.yaml"
    params.write_text("plant:\n  ros__parameters:\n    noise_mode: thermal\n")
    node = launch("c130_fuel_sim", "plant", params_file=params)
    assert wait_for(lambda: node.poll() is not None, 20.0)
    assert node.poll() == 2 and "parameter 'noise_mode' is 'thermal'" in node.output()


def test_standard_qos_overrides_are_accepted_and_applied(launch, session):
    launch("c130_fuel_sim", "plant", extra_args=[
        "--ros-args", "-p", "qos_overrides./fuel/levels.publisher.reliability:=best_effort"])
    probe = session.add(Publisher)
    assert wait_for(lambda: probe.get_publishers_info_by_topic(protocol.LEVELS), 20.0)
    (offered,) = probe.get_publishers_info_by_topic(protocol.LEVELS)
    assert offered.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT


def test_a_qos_override_for_a_topic_the_node_lacks_stops_it_with_its_name(launch):
    node = launch("c130_fuel_sim", "plant", extra_args=[
        "--ros-args", "-p", "qos_overrides./fuel/levls.publisher.depth:=5"])
    assert wait_for(lambda: node.poll() is not None, 20.0), "the node kept running"
    assert node.poll() == 2
    assert "unknown parameter 'qos_overrides./fuel/levls.publisher.depth'" in node.output()
