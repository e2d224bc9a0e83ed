"""One author for the valve commands: a plant told its author takes that node's commands
and refuses every other writer's, counted per writer; a plant told none marks a trial that
more than one writer was matched for as contested. What identifies a sample's writer
here, and that this Fast DDS has no DDS Security to make it more than that."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState

from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.campaign.in_process import simulate_trial
from c130_bringup.experiment.conditions import Condition
from c130_bringup.graph.domains import claimed_domain_id
from c130_bringup.graph.graph import Graph
from c130_bringup.graph.processes import wait_for
from c130_bringup.graph.trial_client import TrialClient
from c130_fuel_sim import contract, model, protocol
from c130_fuel_sim.plant import FuelPlant, run_trial
from c130_fuel_sim.writers import TakenWithWriter, writers_of

TUTORIAL = Path(__file__).resolve().parents[1] / "examples" / "tutorial_all_open.py"
CLOSED = np.zeros(6)


class Rogue(Node):
    """A second controller started by mistake: answers every measurement at once (as a
    rule before the condition's controller has decided), with every valve closed; or,
    ``silent``, only sits on the command topic."""

    def __init__(self, silent: bool = False, **kwargs):
        super().__init__("rogue", **kwargs)
        self.silent, self.sent = silent, 0
        self.pub = self.create_publisher(JointState, protocol.VALVE_CMD, 10)
        self.sub = self.create_subscription(JointState, protocol.LEVELS, self._on_levels,
                                            contract.COMPLETE_QOS)

    def _on_levels(self, msg):
        if not self.silent:
            self.pub.publish(contract.valves_msg(msg.header.stamp, CLOSED, "rogue"))
            self.sent += 1


class Listener(Node):
    def __init__(self, **kwargs):
        super().__init__("listener", **kwargs)
        self.infos, self.writers = [], []
        self.create_subscription(JointState, "/x", lambda msg, info: self.infos.append(info), 10)
        self.create_subscription(JointState, "/x", lambda data, gid: self.writers.append(gid),
                                 10, raw=True, callback_group=TakenWithWriter())


class Talker(Node):
    def __init__(self, name: str, **kwargs):
        super().__init__(name, **kwargs)
        self.pub = self.create_publisher(JointState, "/x", 10)


def test_a_samples_writer_reaches_python_through_rcl_only_and_is_the_graphs_endpoint(session):
    """rclpy's message info here names no writer (rclpy added ``publisher_gid`` after this
    wheel); rcl's take does: each sample's GID is its writer's endpoint GID in the graph."""
    listener = session.add(Listener)
    talkers = [session.add(Talker, name=name) for name in ("alice", "bob")]
    assert wait_for(lambda: all(t.pub.get_subscription_count() == 2 for t in talkers), 20.0)
    for talker in talkers * 3:
        talker.pub.publish(JointState())
    assert wait_for(lambda: len(listener.writers) == 6 and len(listener.infos) == 6, 20.0)
    assert set(listener.infos[0]) == {"source_timestamp", "received_timestamp",
                                      "publication_sequence_number",
                                      "reception_sequence_number"}
    named = writers_of(listener, "/x")
    assert sorted(named[gid] for gid in listener.writers) == ["/alice"] * 3 + ["/bob"] * 3


def test_a_foreign_writer_answering_at_once_changes_nothing_and_is_counted(tmp_path):
    condition = Condition(0, "mpc", params=(("horizon", 2),), trials=2)
    with claimed_domain_id() as domain_id, \
            Graph(condition, tmp_path, domain_id, seed=4, faults=[1, 3],
                  fault_draw="sequential") as graph:
        rogue = graph.session.add(Rogue)
        assert wait_for(lambda: rogue.pub.get_subscription_count() == 2, 20.0)  # plant, recorder
        results = [graph.run_trial() for _ in range(2)]
        graph.settle()
        client = graph.client
        assert wait_for(lambda: int(client.diagnostics["rejected_foreign"]) == rogue.sent, 20.0)
        status = dict(client.diagnostics)
    assert status["command_author"] == "/mpc"
    assert status["foreign_writers"] == f"/rogue={rogue.sent}"
    trials = recorded_trials(Bag(graph.bag))
    for result, trial in zip(results, trials):
        expected = simulate_trial(condition, trial.scenario, int(trial.started["seed"]),
                                  4).true_levels
        np.testing.assert_array_equal(trial.true_levels, expected)
        assert (result.outcome, result.missed_deadlines) == ("completed", 0)
        # the rogue's commands refused while the trial ran (those it sent after the end, as it
        # lags, count in the total above); none of them moved the plant (or the controller's
        # would have come too late: a stale stamp)
        refused = int(trial.ended["rejected_foreign"])
        assert trial.ended["foreign_writers"] == (f"/rogue={refused}" if refused else "")
        assert (trial.ended["contested"], trial.ended["rejected_commands"]) == ("", "0")
    # how many fall inside a trial is the machine's pace (a loaded one once had none of a
    # trial's inside it): inside the two trials, some
    assert 0 < sum(int(t.ended["rejected_foreign"]) for t in trials) <= rogue.sent
    log = (graph.logs / "plant.log").read_text()
    assert log.count("refused the valve commands of /rogue") == 1, log


def test_a_plant_with_no_author_marks_a_trial_two_writers_were_matched_for_contested(
        launch, session):
    launch("c130_fuel_sim", "plant", {"autostart": False, "seed": 2})
    launch("c130_fuel_sim", "fault_injector", {"fault": 5})
    launch("c130_ftc_controllers", "none")
    session.add(Rogue, silent=True)
    client = session.add(TrialClient)
    client.wait_ready()
    assert wait_for(lambda: client.command_publishers() == 2, 20.0)
    ended = client.wait_trial_end(int(client.start_trial()["trial"]), 60.0)
    assert ended["contested"] == f"2 writers matched on {protocol.VALVE_CMD}"
    assert (ended["outcome"], ended["rejected_foreign"]) == ("completed", "0")
    expected = run_trial(FuelPlant(scenario=model.paper_scenario(5), seed=2),
                         lambda m, k: CLOSED)["true_levels"]
    np.testing.assert_array_equal(client.trial_levels(int(ended["trial"])), expected)


def test_a_users_node_is_the_author_once_its_writer_has_matched(tmp_path):
    condition = Condition(0, "tutorial_all_open", command=f"{sys.executable} {TUTORIAL}",
                          trials=1)
    with claimed_domain_id() as domain_id, \
            Graph(condition, tmp_path, domain_id, seed=0, faults=[2],
                  fault_draw="sequential") as graph:
        result = graph.run_trial()
        author = graph.client.diagnostics["command_author"]
    assert author == "/tutorial_all_open"
    assert (result.outcome, result.missed_deadlines) == ("completed", 0)


# --- DDS Security -----------------------------------------------------------------------
KEYSTORE = """
    set -e
    mkdir -p public private enclaves/probe
    openssl ecparam -name prime256v1 -genkey -noout -out private/ca.key.pem
    openssl req -x509 -new -key private/ca.key.pem -subj /CN=c130_ca -days 2 \\
        -out public/ca.cert.pem
    cd enclaves/probe
    cp ../../public/ca.cert.pem identity_ca.cert.pem
    cp ../../public/ca.cert.pem permissions_ca.cert.pem
    openssl ecparam -name prime256v1 -genkey -noout -out key.pem
    openssl req -new -key key.pem -subj /CN=probe -out probe.csr
    openssl x509 -req -in probe.csr -CA identity_ca.cert.pem -CAkey ../../private/ca.key.pem \\
        -CAcreateserial -days 2 -out cert.pem
    for doc in governance permissions; do
      openssl smime -sign -text -in $doc.xml -out $doc.p7s -signer identity_ca.cert.pem \\
          -inkey ../../private/ca.key.pem
    done
"""
GOVERNANCE = """<?xml version="1.0" encoding="UTF-8"?>
<dds><domain_access_rules><domain_rule><domains><id_range><min>0</min><max>232</max></id_range>
</domains><allow_unauthenticated_participants>false</allow_unauthenticated_participants>
<enable_join_access_control>true</enable_join_access_control>
<discovery_protection_kind>ENCRYPT</discovery_protection_kind>
<liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
<rtps_protection_kind>SIGN</rtps_protection_kind><topic_access_rules><topic_rule>
<topic_expression>*</topic_expression><enable_discovery_protection>true</enable_discovery_protection>
<enable_liveliness_protection>true</enable_liveliness_protection>
<enable_read_access_control>true</enable_read_access_control>
<enable_write_access_control>true</enable_write_access_control>
<metadata_protection_kind>ENCRYPT</metadata_protection_kind>
<data_protection_kind>ENCRYPT</data_protection_kind></topic_rule></topic_access_rules>
</domain_rule></domain_access_rules></dds>"""
PERMISSIONS = """<?xml version="1.0" encoding="UTF-8"?>
<dds><permissions><grant name="/probe"><subject_name>CN=probe</subject_name><validity>
<not_before>2020-01-01T00:00:00</not_before><not_after>2040-01-01T00:00:00</not_after>
</validity><allow_rule><domains><id_range><min>0</min><max>232</max></id_range></domains>
<publish><topics><topic>*</topic></topics></publish><subscribe><topics><topic>*</topic>
</topics></subscribe></allow_rule><default>DENY</default></grant></permissions></dds>"""


@pytest.mark.skipif(shutil.which("openssl") is None, reason="openssl makes the keystore")
def test_this_fast_dds_has_no_dds_security_and_refuses_a_node_that_asks_for_it(tmp_path,
                                                                               domain_id):
    """A keystore as sros2 lays it out (identity and permissions CA, the enclave's key and
    certificate, signed governance and permissions): with ROS_SECURITY_ENABLE this rmw
    builds a participant with the security plugins, and this wheel's Fast DDS has none.
    Should a wheel bring them, this fails: offer ``--secure`` then (README)."""
    enclave = tmp_path / "enclaves" / "probe"
    enclave.mkdir(parents=True)
    (enclave / "governance.xml").write_text(GOVERNANCE)
    (enclave / "permissions.xml").write_text(PERMISSIONS)
    subprocess.run(["bash", "-c", textwrap.dedent(KEYSTORE)], cwd=tmp_path, check=True,
                   capture_output=True)
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id), "ROS_SECURITY_ENABLE": "true",
           "ROS_SECURITY_STRATEGY": "Enforce", "ROS_SECURITY_KEYSTORE": str(tmp_path),
           "ROS_SECURITY_ENCLAVE_OVERRIDE": "/probe"}
    probe = subprocess.run([sys.executable, "-c", "import rclpy; rclpy.init(); "
                            "rclpy.create_node('probe'); print('secured')"],
                           env=env, capture_output=True, text=True, timeout=60)
    assert f"Found security directory: {enclave}" in probe.stdout + probe.stderr
    assert probe.returncode != 0 and "secured" not in probe.stdout
    assert "This Fast DDS version doesn't have the security libraries" in probe.stderr
