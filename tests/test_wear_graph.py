"""Wear through the graph: the plant's /fuel/health, published at every measurement,
recorded, equal to the in-process stream, and read by no controller, estimator or
diagnoser; faults that grow through DDS trial for trial as in-process, and from
``bringup --fault``."""
from __future__ import annotations

import csv

import numpy as np
import yaml

from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.graph import processes
from c130_bringup.graph.processes import wait_for
from c130_bringup.graph.trial_client import TrialClient
from c130_fuel_sim import contract, faults, protocol
from test_campaign import TRANSPORT_FREE, campaign

#: Our nodes that act on what they are told, never on the plant's truth.
DECIDERS = ("mpc", "estimator", "diagnoser")


def test_no_controller_estimator_or_diagnoser_reads_the_plants_truth(launch, session,
                                                                     tmp_path):
    """A running graph with a controller on the estimator's estimates and the diagnoser
    in the loop: each of them reads the measurements, none reads /fuel/true_levels or
    /fuel/health; the recorder reads both. (Every controller runs the one controller
    node, so mpc's readers are every controller's.)"""
    launch("c130_bringup", "recorder", {"bag": str(tmp_path / "bag")})
    launch("c130_fuel_sim", "plant", {"autostart": False})
    launch("c130_fuel_sim", "fault_injector", {"fault": "leak T2 ramp=10",
                                               "announce_diagnosis": False})
    launch("c130_ftc_controllers", "estimator")
    launch("c130_ftc_controllers", "diagnoser")
    launch("c130_ftc_controllers", "mpc", {"measurement_topic": protocol.ESTIMATED_LEVELS})
    client = session.add(TrialClient, collect_levels=False)
    client.wait_ready()

    def readers(topic):
        return {info.node_name for info in client.get_subscriptions_info_by_topic(topic)}
    assert wait_for(lambda: {"estimator", "diagnoser"} <= readers(protocol.LEVELS)
                    and "mpc" in readers(protocol.ESTIMATED_LEVELS)
                    and all("recorder" in readers(t) for t in contract.TOPICS), 30.0), \
        {t: readers(t) for t in (protocol.LEVELS, protocol.ESTIMATED_LEVELS)}
    ended = client.wait_trial_end(int(client.start_trial()["trial"]), 60.0)
    assert ended["outcome"] == "completed" and ended["scenario"] == "leak T2 ramp=10"
    for topic in protocol.GROUND_TRUTH_TOPICS:
        assert "recorder" in readers(topic) and not readers(topic) & set(DECIDERS), \
            (topic, readers(topic))


def test_bringup_flies_a_pump_that_fails_over_ten_time_units_as_model_md_says(tmp_path,
                                                                             domain_id):
    """model.md's worked value through DDS: one-step MPC, 20.82 and 10.10 stranded."""
    result = processes.run(["ros2", "run", "c130_bringup", "bringup", "--controller", "mpc",
                            "--fault", "pump_degraded T1 ramp=10.0 c=0", "--bag",
                            str(tmp_path / "bag")], 120, env={"ROS_DOMAIN_ID": str(domain_id)})
    assert result.returncode == 0, result.stderr
    assert "pump_degraded T1 c=0 ramp=10, seed 0" in result.stdout, result.stdout
    assert "max imbalance 20.82," in result.stdout and "stranded fuel 10.10," in result.stdout


def test_bringup_refuses_a_ramp_on_a_kind_that_has_none_naming_it(tmp_path):
    result = processes.run(["ros2", "run", "c130_bringup", "bringup", "--controller", "mpc",
                            "--fault", "valve_stuck_open V2 ramp=5", "--bag",
                            str(tmp_path / "b")], 60)
    assert result.returncode == 2, result.stderr
    assert "fault 'valve_stuck_open V2 ramp=5': valve_stuck_open has no ramp" in result.stderr
    assert not (tmp_path / "b").exists()


SCENARIOS = ["leak T2 ramp=10",
             "pump_degraded T1 c=0 ramp=10 + valve_degraded V1 onset=3 + "
             "sensor_bias T3 b=-6 ramp=4",
             "none", "pump_degraded T4 c=0.25 onset=2"]


def test_health_through_dds_is_recorded_and_is_the_in_process_stream(tmp_path):
    config = tmp_path / "wear.yaml"
    config.write_text(yaml.safe_dump({
        "trials": 4, "seed": 3, "fault_draw": "sequential", "faults": SCENARIOS,
        "conditions": [{"controller": "mpc", "noise": 0.02},
                       {"controller": "mpc", "plant_dt": 0.5, "control_period": 1,
                        "estimator": "kalman", "noise": 0.02}]}))
    outs = {}
    for transport in ("dds", "in-process"):
        out = outs[transport] = tmp_path / transport
        result = campaign(config, out, transport=transport)
        assert result.returncode == 0, result.stdout + result.stderr
        evaluated = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)], 300)
        assert evaluated.returncode == 0, evaluated.stderr
    rows = {transport: [{k: row[k] for k in (*TRANSPORT_FREE, "stranded_fuel")}
                        for row in csv.DictReader(open(out / "trials.csv"))]
            for transport, out in outs.items()}
    assert rows["dds"] == rows["in-process"]
    assert [row["fault"] for row in rows["dds"][:4]] == \
        [str(faults.parse(s)) for s in SCENARIOS]
    for condition in sorted(p.name for p in outs["dds"].iterdir() if (p / "bag").is_dir()):
        graph, ours = (recorded_trials(Bag(outs[t] / condition / "bag")) for t in outs)
        assert len(graph) == len(ours) == 4
        for theirs, mine, text in zip(graph, ours, SCENARIOS):
            scenario = faults.parse(text)
            assert theirs.health_channels == mine.health_channels == \
                scenario.health_channels()
            np.testing.assert_array_equal(theirs.health.view(np.uint64),
                                          mine.health.view(np.uint64))
            times = (mine.health_stamps - mine.stamps[0]) / 1e9
            np.testing.assert_array_equal(times, (theirs.health_stamps - theirs.stamps[0])
                                          / 1e9)
            # at every measurement, the final one's too: the truth at its time
            assert len(times) == int(mine.ended["steps"]) + 1
            np.testing.assert_array_equal(
                mine.health, np.array([scenario.health(t) for t in times]).reshape(
                    len(times), -1))
    first = recorded_trials(Bag(outs["dds"] / sorted(
        p.name for p in outs["dds"].iterdir() if (p / "bag").is_dir())[0] / "bag"))[0]
    assert first.health_channels == ("leak T2 F",)
    assert first.health[:3, 0].tolist() == [np.inf, 80.0, 40.0]   # F / phi: inf, 8/0.1, 8/0.2
