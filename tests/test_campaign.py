"""End to end: campaigns through the DDS graph, read back from their bags."""
from __future__ import annotations

import csv
import json
import shutil
import signal
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from c130_bringup.bags import rosbag2
from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.campaign.in_process import simulate_trial
from c130_bringup.experiment.conditions import Condition
from c130_bringup.experiment.config import load_campaign
from c130_bringup.graph import processes
from c130_bringup.graph.domains import claimed_domain_id
from c130_bringup.graph.graph import Graph
from c130_bringup.graph.processes import wait_for
from c130_fuel_sim import contract, protocol
from graph_helpers import KillAtStep, processes_mentioning

SMOKE = Path(__file__).resolve().parents[1] / "src" / "c130_bringup" / "config" / "smoke.yaml"
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def campaign(config, out, jobs=2, timeout=600, transport="dds"):
    return processes.run(["ros2", "run", "c130_bringup", "campaign", "--config", str(config),
                          "--out", str(out), "--jobs", str(jobs), "--transport", transport],
                         timeout)


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke")
    result = campaign(SMOKE, out)
    assert result.returncode == 0, result.stdout + result.stderr
    return out, result


@pytest.fixture(scope="module")
def smoke_in_process(tmp_path_factory):
    """The smoke campaign without the middleware."""
    out = tmp_path_factory.mktemp("smoke_in_process")
    result = campaign(SMOKE, out, transport="in-process")
    assert result.returncode == 0, result.stderr
    return out


def trial_series(bag_dir):
    """Per ended trial (from the bag alone): its end event's fields and its true levels."""
    return [(trial.ended, trial.true_levels) for trial in recorded_trials(Bag(bag_dir))
            if trial.ended]


def test_every_condition_completes_with_every_trial_in_its_bag(smoke):
    out, result = smoke
    config = load_campaign(SMOKE)
    summary = json.loads((out / "campaign.json").read_text())
    assert [c["status"] for c in summary["conditions"]] == ["complete"] * len(config.conditions)
    n = len(config.conditions)
    assert f"{n} of {n} conditions complete" in result.stdout
    assert "trials/s" in result.stderr and "ETA" in result.stderr
    for condition in config.conditions:
        trials = trial_series(out / condition.name / "bag")
        assert [int(v["trial"]) for v, _ in trials] == list(range(condition.trials))
        assert all(v["outcome"] == "completed" for v, _ in trials)


def test_nodes_whose_qos_all_match_log_no_incompatibility(smoke):
    """Every reader and writer of the campaign's graphs agrees on QoS and types, so a
    warning of an incompatibility is a spurious event taken by a spin (seen once: events
    taken that had not happened, and a recorder that missed the controller's topics)."""
    out, _ = smoke
    logs = sorted((out / "logs").glob("job*/*.log"))
    assert logs
    warned = [f"{log.parent.name}/{log.name}: {line}" for log in logs
              for line in log.read_text().splitlines() if "ncompatible" in line]
    assert warned == []


def test_bags_open_with_rosbags_and_decode_to_what_was_published(smoke):
    out, _ = smoke
    condition = load_campaign(SMOKE).conditions[3]  # mpc, sensor noise
    bag_dir = out / condition.name / "bag"
    ours = [(m.topic, m.log_time_ns, m.message) for m in Bag(bag_dir).messages()]
    with Reader(bag_dir) as reader:
        connections = {c.topic: c for c in reader.connections}
        theirs = [(c.topic, t, TYPESTORE.deserialize_cdr(raw, c.msgtype))
                  for c, t, raw in reader.messages()]
        assert reader.message_count == len(ours)
    # a channel per topic that carried a message: this condition has no estimator, and
    # no prognoser
    assert set(connections) == set(contract.TOPICS) - {protocol.ESTIMATED_LEVELS,
                                                       protocol.PROGNOSIS}
    for (topic, stamp, mine), (their_topic, their_stamp, other) in zip(ours, theirs):
        assert (topic, stamp) == (their_topic, their_stamp)
        if topic in (protocol.LEVELS, protocol.TRUE_LEVELS, protocol.VALVE_CMD):
            assert list(other.name) == list(mine.name)
            np.testing.assert_array_equal(other.position, mine.position)
            assert (other.header.stamp.sec, other.header.stamp.nanosec) == \
                (mine.header.stamp.sec, mine.header.stamp.nanosec)
    # the channel metadata rosbag2 needs, read back, not only the messages
    for topic, connection in connections.items():
        (qos, *_) = connection.ext.offered_qos_profiles
        assert qos.reliability.name.lower() == "reliable", topic
        assert qos.durability.name.lower() == "transient_local", topic
        assert connection.ext.serialization_format == "cdr"
        assert connection.digest.startswith("RIHS01_"), topic
    metadata = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert (metadata["version"], metadata["storage_identifier"]) == (9, "mcap")
    assert metadata["custom_data"]["controller"] == "mpc"
    assert metadata["custom_data"]["density"] == "0.5"
    bag = Bag(bag_dir)
    list(bag.raw_messages([protocol.CLOCK]))
    assert bag.complete and bag.metadata["c130_condition"]["condition"] == condition.name
    assert "serialized_metadata" in bag.metadata["rosbag2"]


def test_the_mcap_profile_schema_and_compression(smoke):
    from mcap.reader import make_reader
    out, _ = smoke
    path = next((out / load_campaign(SMOKE).conditions[0].name / "bag").glob("*.mcap"))
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas["sensor_msgs/msg/JointState"].encoding == "ros2msg"
        assert schemas["sensor_msgs/msg/JointState"].data.decode() == \
            rosbag2.message_definition("sensor_msgs/msg/JointState")
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert all("offered_qos_profiles" in c.metadata for c in summary.channels.values())
        assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {"zstd"}


def test_dds_trials_equal_the_in_process_trials_value_for_value(smoke):
    out, _ = smoke
    config = load_campaign(SMOKE)
    for condition in config.conditions:
        for values, levels in trial_series(out / condition.name / "bag"):
            expected = simulate_trial(condition, int(values["fault"]), int(values["seed"]),
                                      config.seed).true_levels
            np.testing.assert_array_equal(levels, expected, err_msg=condition.name)


#: What trials.csv says of a trial that does not depend on the transport that ran it.
TRANSPORT_FREE = ("condition", "trial", "seed", "fault", "steps", "max_imbalance",
                  "total_imbalance", "missed_deadlines", "evaluations_per_step", "outcome",
                  "excluded")


def test_in_process_the_same_campaign_writes_the_same_bags_and_trials(smoke, smoke_in_process):
    out, _ = smoke
    inside = smoke_in_process
    for directory in (out, inside):
        evaluated = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(directory)],
                                  120)
        assert evaluated.returncode == 0, evaluated.stderr

    def rows(directory):
        return [{k: row[k] for k in TRANSPORT_FREE}
                for row in csv.DictReader(open(directory / "trials.csv"))]
    assert rows(inside) == rows(out)  # metric for metric, as repr floats: to the last bit
    for condition in load_campaign(SMOKE).conditions:
        theirs, ours = Bag(out / condition.name / "bag"), Bag(inside / condition.name / "bag")

        def counts(bag):
            return Counter(m.topic for m in bag.raw_messages())
        mine, graph = counts(ours), counts(theirs)
        # a graph's controller may answer a trial's final state before it sees the end
        # event (the plant ignores that answer), and so may the next condition's new
        # controller, from the plant's history, this condition's last; the graph adds its
        # status reports
        answers = (protocol.VALVE_CMD, protocol.DECISIONS)
        for topic in answers:
            assert 0 <= graph.pop(topic) - mine.pop(topic) <= condition.trials + 1, \
                condition.name
        # one announcement of each kind a trial: none lost (their writers keep a history)
        for topic in (protocol.LEAK, protocol.DIAGNOSIS):
            assert graph.pop(topic) == mine.pop(topic) == condition.trials, condition.name
        graph.pop(protocol.DIAGNOSTICS)
        assert mine == graph, condition.name
        assert ours.complete and ours.metadata["c130_condition"]["identity_digest"] != \
            theirs.metadata["c130_condition"]["identity_digest"]  # the transport differs
    plan = json.loads((inside / "campaign.json").read_text())
    assert plan["transport"] == "in-process"


#: What a trial event says that the wall clock measured, and the scenario's id: the fault
#: injector numbers its announcements over its graph's life (a job's graph serves
#: condition after condition), the in-process transport from 0 in each condition.
NOT_THE_TRIALS = ("response_ms", "scenario_id")


def test_the_trial_events_of_both_transports_carry_the_same_fields_and_values(
        smoke, smoke_in_process):
    """One builder of trial events (``TrialAccount``) for the plant node and the in-process
    transport: the same fields in the same order, every value equal but the wall clock's
    (and the graph's count of announcements)."""
    def events(directory, condition):
        found = []
        for item in Bag(directory / condition.name / "bag").messages([protocol.TRIAL_EVENTS]):
            values = protocol.find_status(item.message, protocol.TRIAL_STATUS)
            if values is not None:
                found.append((protocol.stamp_ns(item.message.header.stamp), values))
        return sorted(found, key=lambda event: event[0])
    for condition in load_campaign(SMOKE).conditions:
        graph, ours = events(smoke[0], condition), events(smoke_in_process, condition)
        assert len(graph) == len(ours) == 2 * condition.trials, condition.name
        for (_, theirs), (_, mine) in zip(graph, ours):
            assert list(theirs) == list(mine), condition.name  # the fields, in order
            assert {k: v for k, v in theirs.items() if k not in NOT_THE_TRIALS} == \
                {k: v for k, v in mine.items() if k not in NOT_THE_TRIALS}, condition.name


def test_a_rerun_resumes_and_keeps_finished_conditions(smoke):
    out, _ = smoke
    bags = sorted(out.glob("*/bag/*.mcap"))
    before = {path: path.stat().st_mtime_ns for path in bags}
    result = campaign(SMOKE, out)
    assert result.returncode == 0, result.stderr
    config = load_campaign(SMOKE)
    assert f"{sum(c.trials for c in config.conditions)} kept from before" in result.stderr
    for condition in config.conditions:
        assert f"{condition.name}: kept (identity unchanged)" in result.stderr
    assert {path: path.stat().st_mtime_ns for path in bags} == before


def tiny(path, **top):
    """A one-condition campaign file (all_open, one trial, fault 2 unless told)."""
    path.write_text(yaml.safe_dump({"trials": 1, "seed": 0, "faults": [2],
                                    "fault_draw": "sequential",
                                    "conditions": [{"controller": "all_open"}], **top}))
    return path


def test_a_changed_seed_or_trials_runs_the_condition_again_and_says_why(tmp_path):
    config, out = tmp_path / "tiny.yaml", tmp_path / "out"
    assert campaign(tiny(config), out, jobs=1).returncode == 0
    (name,) = [p.name for p in out.iterdir() if (p / "condition.json").exists()]
    first = json.loads((out / name / "condition.json").read_text())
    assert first["identity"]["nodes"]["all_open"]["seed"] == 0
    assert first["identity"]["version"]["source_sha256"]

    again = campaign(tiny(config, seed=7), out, jobs=1)
    assert again.returncode == 0, again.stderr
    assert f"{name}: running again: changed since it ran: " in again.stderr
    assert "seed 0 -> 7" in again.stderr
    ((ended, _),) = trial_series(out / name / "bag")
    assert ended["seed"] == "7", "the old bag was kept"

    more = campaign(tiny(config, seed=7, trials=2), out, jobs=1)
    assert "1 trials kept from before, 1 to run (trials 1 -> 2)" in more.stderr
    assert [v["trial"] for bag in ("bag", "bag_from1")
            for v, _ in trial_series(out / name / bag)] == ["0", "1"]
    kept = campaign(tiny(config, seed=7, trials=2), out, jobs=1)
    assert f"{name}: kept (identity unchanged)" in kept.stderr


def test_evaluate_in_two_processes_writes_what_one_writes(smoke, tmp_path):
    import shutil
    out, _ = smoke
    written = {}
    for jobs in (1, 2):
        copy = tmp_path / "campaign"  # one path for both: the report names its directory
        shutil.rmtree(copy, ignore_errors=True)
        shutil.copytree(out, copy, ignore=shutil.ignore_patterns("*.csv", "*.md", "*.png"))
        result = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(copy),
                                "--jobs", str(jobs)], 120)
        assert result.returncode == 0, result.stderr
        written[jobs] = {name: (copy / name).read_bytes()
                         for name in ("trials.csv", "summary.csv", "report.md")}
    assert len(load_campaign(SMOKE).conditions) > 1  # so that two processes share them
    assert written[2] == written[1]


def test_evaluate_refuses_jobs_below_one(tmp_path):
    result = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(tmp_path),
                            "--jobs", "0"], 60)
    assert result.returncode == 2
    assert "--jobs must be at least 1, not 0" in result.stderr


def test_the_identity_is_recorded_in_the_bag_and_evaluate_refuses_mixed_runs(tmp_path):
    config, out = tmp_path / "tiny.yaml", tmp_path / "out"
    assert campaign(tiny(config), out, jobs=1).returncode == 0
    other = tmp_path / "other"
    assert campaign(tiny(config, seed=5), other, jobs=1).returncode == 0
    (name,) = [p.name for p in out.iterdir() if (p / "condition.json").exists()]
    record = json.loads((out / name / "condition.json").read_text())
    bag = Bag(out / name / "bag")
    list(bag.raw_messages([]))
    assert bag.metadata["c130_condition"]["identity_digest"] == record["identity_digest"]
    assert json.loads(bag.metadata["c130_condition"]["identity"]) == record["identity"]
    # a bag of another run beside this one's: the same condition, another identity
    import shutil
    shutil.copytree(other / name / "bag", out / name / "bag_1")
    result = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)], 120)
    assert result.returncode == 1
    assert "were recorded by different runs (seed 0 -> 5" in result.stderr


def test_two_campaigns_at_once_never_see_each_other(tmp_path, commands):
    def config(name, seed, fault):
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump({"trials": 3, "seed": seed, "faults": [fault],
                                        "fault_draw": "sequential",
                                        "conditions": [{"controller": "mpc"}]}))
        return path

    runs = {name: commands(["ros2", "run", "c130_bringup", "campaign", "--config",
                            str(config(name, seed, fault)), "--out", str(tmp_path / name)])
            for name, seed, fault in (("a", 100, 2), ("b", 200, 5))}
    for proc in runs.values():
        assert proc.wait(timeout=300) == 0, proc.stderr.read()
    for name, seed, fault in (("a", 100, 2), ("b", 200, 5)):
        (bag,) = (tmp_path / name).glob("*/bag")
        trials = trial_series(bag)
        assert [(v["seed"], v["fault"]) for v, _ in trials] == \
            [(str(seed + i), str(fault)) for i in range(3)]


@pytest.mark.usefixtures("udp_only")
def test_a_controller_killed_mid_trial_is_restarted_and_the_trial_runs_again(tmp_path):
    """The kill lands at the trial's second state, with 278 steps left (a plant step of
    0.1): at the paper's step 27 were left, and a loaded CI machine had ended the trial
    before the killer's callback ran."""
    condition = Condition(0, "mpc", trials=2, dt=0.1)
    with claimed_domain_id() as domain_id, \
            Graph(condition, tmp_path, domain_id, seed=0, faults=[1],
                  fault_draw="sequential") as graph:
        killer = graph.session.add(KillAtStep, pid=lambda: graph.nodes["controller"].proc.pid,
                                   trial=0, step=1)
        assert wait_for(lambda: killer.sub.get_publisher_count() > 0, 20.0)
        first = graph.run_trial()
        second = graph.run_trial()
    assert killer.killed_at is not None
    assert (first.outcome, first.attempts, first.missed_deadlines) == ("completed", 2, 0)
    assert graph.reruns == [{"trial": 0, "attempt": 2,
                             "why": f"controller exited with -{int(signal.SIGKILL)}"}]
    assert (second.outcome, second.attempts, dict(graph.restarts)) == \
        ("completed", 1, {"controller": 1})
    assert graph.died == {}
    expected = simulate_trial(condition, first.fault, first.seed, 0).true_levels
    (trial, _) = recorded_trials(Bag(graph.bag))
    np.testing.assert_array_equal(trial.true_levels, expected)


@pytest.mark.parametrize("setting, why", [
    ("dt: 0.5", "the controller's dt 0.5 differs from the plant's dt 1.0; set dt for both"),
    ("control_period: 2.0", "the controller's control_period 2.0 differs from the plant's "
     "1.0; set control_period for both")])
def test_a_controller_whose_step_is_not_the_plants_refuses_the_trial_and_it_fails(
        tmp_path, setting, why):
    params = tmp_path / "controller_dt.yaml"
    params.write_text(f"mpc:\n  ros__parameters:\n    {setting}\n")  # the plant keeps 1, 1
    with claimed_domain_id() as domain_id, \
            Graph(Condition(0, "mpc", trials=1), tmp_path, domain_id, seed=0, faults=[1],
                  fault_draw="sequential", command_timeout=0.2, params_file=params) as graph:
        result = graph.run_trial(timeout=60)
    assert result.outcome == "failed"
    assert result.reason == f"controller refused: {why}"
    assert "refusing trial 0" in (tmp_path / "logs" / "controller.log").read_text()
    (recorded,) = recorded_trials(Bag(graph.bag))
    assert recorded.controller_errors == [result.reason.removeprefix("controller refused: ")]


def test_an_interrupted_campaign_is_reported_as_incomplete_not_hidden(tmp_path, commands):
    out = tmp_path / "out"
    proc = commands(["ros2", "run", "c130_bringup", "campaign", "--config", str(SMOKE),
                     "--out", str(out), "--jobs", "1"])
    first = load_campaign(SMOKE).conditions[0]
    assert wait_for(lambda: (out / first.name / "condition.json").exists(), 120.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "interrupted" in err, err
    result = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)], 120)
    assert result.returncode == 1 and "missing or incomplete" in result.stderr
    report = (out / "report.md").read_text()
    missing = [c.name for c in load_campaign(SMOKE).conditions[1:]]
    assert f"Missing or incomplete: {len(missing)} of {len(missing) + 1} conditions" in report
    for name in missing:
        assert f"- `{name}`: " in report
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert rows[0]["condition"] == first.name and rows[0]["trials"] == str(first.trials)


def test_make_demo_fails_when_its_campaign_fails_and_still_evaluates(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("conditions:\n  - {controller: pid}\n")
    result = processes.run(["make", "-C", str(SMOKE.parents[3]), "demo", f"DEMO_CONFIGS={bad}",
                            "DEMO_IN_PROCESS_CONFIGS=", f"DEMO_RESULTS={tmp_path / 'out'}"],
                           300)
    assert result.returncode != 0
    assert "unknown controller 'pid'" in result.stderr
    assert "evaluate: no condition bags" in result.stderr      # the evaluation still ran
    assert "demo: FAILED" in result.stderr


def test_config_mistakes_stop_the_campaign_with_one_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("conditions:\n  - {controller: mpc}\n  - {controller: pid}\n")
    result = campaign(path, tmp_path / "out")
    assert result.returncode == 2
    assert result.stderr.strip() == (f"campaign: {path}:3: conditions[1].controller: unknown "
                                     "controller 'pid' (choose from all_open, mpc, neural_rl, "
                                     "none, offline_rl, online_rl, random)")


def test_bringup_runs_one_trial_and_records_it(tmp_path, domain_id):
    bag = tmp_path / "one" / "bag"
    result = processes.run(["ros2", "run", "c130_bringup", "bringup", "--controller",
                            "offline_rl", "--fault", "4", "--noise", "0.02", "--bag", str(bag)],
                           120, env={"ROS_DOMAIN_ID": str(domain_id)})
    assert result.returncode == 0, result.stderr
    assert ", leak TRA, " in result.stdout and "completed" in result.stdout
    ((values, levels),) = trial_series(bag)
    expected = simulate_trial(Condition(0, "offline_rl", noise=0.02), 4, 0, 0).true_levels
    np.testing.assert_array_equal(levels, expected)


def test_bringup_refuses_a_fault_it_cannot_read_before_it_starts_a_node(tmp_path):
    result = processes.run(["ros2", "run", "c130_bringup", "bringup", "--controller", "mpc",
                            "--fault", "pump_failure V1", "--bag", str(tmp_path / "b")], 60)
    assert result.returncode == 2, result.stderr
    assert "fault 'pump_failure V1': pump_failure takes a tank" in result.stderr
    assert not (tmp_path / "b").exists()


def test_evaluate_equals_what_rosbags_reads_from_the_bags(smoke):
    out, _ = smoke
    result = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)], 300)
    assert result.returncode == 0, result.stderr
    assert "report:" in result.stdout
    for name in ("trials.csv", "summary.csv", "report.md", "fig_trials.png",
                 "fig_policies.png", "fig_noise.png", "fig_density.png"):
        assert (out / name).stat().st_size > 0, name
    rows = list(csv.DictReader(open(out / "trials.csv")))
    config = load_campaign(SMOKE)
    assert len(rows) == sum(c.trials for c in config.conditions)
    arms = np.array([3, 2, 1, -1, -2, -3])
    for condition in config.conditions:
        with Reader(out / condition.name / "bag") as reader:
            events, levels = [], {}
            for connection, _, raw in reader.messages():
                if connection.topic not in (protocol.TRIAL_EVENTS, protocol.TRUE_LEVELS):
                    continue
                msg = TYPESTORE.deserialize_cdr(raw, connection.msgtype)
                stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                if connection.topic == protocol.TRUE_LEVELS:
                    levels[stamp] = np.array(msg.position)
                else:
                    values = {kv.key: kv.value for kv in msg.status[0].values}
                    events.append((stamp, msg.status[0].message, values))
        starts = {v["trial"]: s for s, kind, v in events if kind == "started"}
        mine = [r for r in rows if r["condition"] == condition.name]
        for end, _, values in [e for e in events if e[1] == "ended"]:
            series = [abs(arms @ levels[s]) for s in sorted(levels)
                      if starts[values["trial"]] <= s <= end]
            row = next(r for r in mine if r["trial"] == values["trial"])
            assert float(row["max_imbalance"]) == pytest.approx(max(series), rel=1e-5)
            assert float(row["total_imbalance"]) == pytest.approx(  # spacing: the substep
                sum((a + b) / 2 for a, b in zip(series, series[1:])) * float(values["dt"]),
                rel=1e-5)
            assert (row["fault"], row["seed"], row["steps"]) == \
                (str(protocol.scenario_of(values)), values["seed"], values["steps"])
            assert row["controller"] == condition.controller
    summary = list(csv.DictReader(open(out / "summary.csv")))
    assert [s["condition"] for s in summary] == [c.name for c in config.conditions]


def test_ctrl_c_during_bringup_leaves_no_process_and_a_readable_bag(tmp_path, domain_id,
                                                                   commands):
    bag = tmp_path / "run" / "bag"
    proc = commands(["ros2", "run", "c130_bringup", "bringup", "--controller", "mpc",
                     "--fault", "1", "--bag", str(bag), "--params", str(_slow_mpc(tmp_path))],
                    env={"ROS_DOMAIN_ID": str(domain_id)})
    # wait until the trial is under way: the recorder has written a step's measurement
    assert wait_for(lambda: any(True for _ in Bag(bag).raw_messages([protocol.LEVELS]))
                    if list(bag.glob("*.mcap")) else False, 60.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err, err
    assert wait_for(lambda: not processes_mentioning(str(tmp_path)), 10.0), \
        processes_mentioning(str(tmp_path))
    with Reader(bag) as reader:
        assert reader.message_count > 0


def _slow_mpc(tmp_path):
    """A params file that makes MPC take long over each step (horizon 3)."""
    path = tmp_path / "slow.yaml"
    path.write_text("mpc:\n  ros__parameters:\n    horizon: 3\n")
    return path


def test_a_graph_serves_the_next_condition_with_new_processes_only_where_needed(tmp_path):
    """One graph, four conditions: parameters only (another noise and dt), another
    controller with the estimator (new processes), and back without it. Each bag holds its
    own condition's trials, numbered from 0, equal to the in-process twin's."""
    conditions = [Condition(0, "mpc", trials=2),
                  Condition(1, "mpc", noise=0.05, dt=0.5, trials=2),
                  Condition(2, "all_open", noise=0.1, estimator="kalman", trials=2),
                  Condition(3, "mpc", density=0.5, trials=2)]
    pids, trials = [], []
    with claimed_domain_id() as domain_id, \
            Graph(conditions[0], tmp_path / "c0", domain_id, seed=5, faults=[1, 2, 3],
                  fault_draw="sequential", logs=tmp_path / "logs") as graph:
        for index, condition in enumerate(conditions):
            if index:
                previous = graph.nodes["controller"]
                graph.switch(condition, tmp_path / f"c{index}")
                if graph.nodes["controller"] is not previous:  # gone before the next trial
                    assert previous.poll() == 0, condition.name
            pids.append({role: node.proc.pid for role, node in graph.nodes.items()})
            trials.append([graph.run_trial() for _ in range(condition.trials)])
    assert pids[1] == pids[0]  # the same processes, new parameters
    assert "estimator" in pids[2] and pids[2]["controller"] != pids[1]["controller"]
    assert {r: p for r, p in pids[2].items() if r not in ("controller", "estimator")} == \
        {r: p for r, p in pids[1].items() if r != "controller"}
    assert "estimator" not in pids[3] and pids[3]["controller"] != pids[2]["controller"]
    for index, condition in enumerate(conditions):
        assert [(t.trial, t.outcome, t.fault) for t in trials[index]] == \
            [(0, "completed", "leak T1"), (1, "completed", "leak T2")], condition.name
        read = Bag(tmp_path / f"c{index}" / "bag")
        recorded = recorded_trials(read)
        assert read.complete and [t.number for t in recorded] == [0, 1], condition.name
        assert read.metadata["c130_condition"]["condition"] == condition.name
        for trial in recorded:
            assert trial.started["run"] == condition.name
            np.testing.assert_array_equal(trial.true_levels, simulate_trial(
                condition, int(trial.started["fault"]), int(trial.started["seed"]),
                5).true_levels, err_msg=condition.name)
            assert not np.isnan(trial.decisions).any(), condition.name  # every step's


def test_jobs_split_the_controllers_between_them_and_keep_their_processes():
    """Two jobs taking conditions in turn: each keeps to its controller while one of its
    conditions is left, and otherwise moves to a controller the other job does not serve
    (each move starts a process), so the second job does not start on the first's."""
    from c130_bringup.campaign.runner import _Pending
    kinds = ["mpc", "mpc", "all_open", "all_open", "online_rl", "online_rl"]
    pending = _Pending([Condition(i, kind, noise=0.01 * i, trials=1)
                        for i, kind in enumerate(kinds)])
    taken, serving = {0: [], 1: []}, {0: None, 1: None}
    for job in [0, 1] * len(kinds):
        condition = pending.take(job, serving[job])
        if condition is not None:
            taken[job].append(condition.controller)
            serving[job] = condition
    assert taken == {0: ["mpc", "mpc", "online_rl"], 1: ["all_open", "all_open", "online_rl"]}


#: Every kind of fault, alone and together, with magnitudes and onsets (one per trial).
SCENARIOS = ["pump_failure T1", "leak T2 F=16 onset=3 + valve_stuck_open V1",
             "leak T1 + sensor_stuck T4 onset=2 + valve_degraded VRA + valve_stuck_closed V3",
             "leak TRA + sensor_bias T3 b=-8"]


def test_fault_scenarios_through_dds_equal_their_in_process_twins(tmp_path):
    """Each kind through the graph, trial for trial as the in-process harness runs it, the
    diagnosis (nominal and late) included; neural_rl, trained on every fault class, acts
    on each, in both transports alike."""
    config = tmp_path / "scenarios.yaml"
    config.write_text(yaml.safe_dump({
        "trials": 4, "seed": 11, "fault_draw": "sequential", "faults": SCENARIOS,
        "conditions": [{"controller": "mpc"},
                       {"controller": "mpc", "noise": 0.05, "estimator": "kalman"},
                       {"controller": "neural_rl", "noise": 0.05},
                       {"controller": "online_rl", "diagnosed_fault": "nominal",
                        "detection_delay": 1}]}))
    rows = {}
    for transport in ("dds", "in-process"):
        out = tmp_path / transport
        result = campaign(config, out, transport=transport)
        assert result.returncode == 0, result.stdout + result.stderr
        evaluate = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)], 300)
        assert evaluate.returncode == 0, evaluate.stderr
        rows[transport] = [{k: row[k] for k in (*TRANSPORT_FREE, "diagnosed", "stranded_fuel")}
                           for row in csv.DictReader(open(out / "trials.csv"))]
    assert rows["dds"] == rows["in-process"]
    by_condition = {}
    for row in rows["dds"]:
        by_condition.setdefault(row["condition"].split("_")[1], []).append(row)
    assert [r["fault"] for r in by_condition["mpc"][:4]] == [
        str(protocol.scenario_of({"scenario": s})) for s in SCENARIOS]
    assert [r["diagnosed"] for r in by_condition["online"]] == [
        "pump_failure T1 onset=1", "leak T2 onset=4 + valve_stuck_open V1 onset=1",
        "leak T1 onset=1 + valve_stuck_closed V3 onset=1 + valve_degraded VRA onset=1 + "
        "sensor_stuck T4 onset=3",
        "leak TRA onset=1 + sensor_bias T3 onset=1"]  # nominal: the default bias, b = 10
    assert [r["excluded"] for r in by_condition["neural"]] == [""] * 4
    assert float(by_condition["mpc"][0]["stranded_fuel"]) > 10  # a failed pump's fuel


def test_evaluate_reads_a_bag_written_before_fault_scenarios(tmp_path):
    """A condition recorded by the version before scenarios (trial events and diagnoses
    with a fault number only) evaluates to the trials that version wrote, each fault
    and diagnosis now in the canonical form."""
    data = Path(__file__).parent / "data" / "before_scenarios"
    out = tmp_path / "old"
    shutil.copytree(data, out, ignore=shutil.ignore_patterns("trials_then.csv"))
    result = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)], 120)
    assert result.returncode == 0, result.stderr
    now = list(csv.DictReader(open(out / "trials.csv")))
    then = list(csv.DictReader(open(data / "trials_then.csv")))
    for mine, old in zip(now, then, strict=True):
        for column in ("trial", "seed", "steps", "max_imbalance", "total_imbalance",
                       "outcome", "excluded"):
            assert mine[column] == old[column], column
        assert mine["fault"] == {"1": "leak T1", "2": "leak T2"}[old["fault"]]
        assert mine["diagnosed"] == "leak T2 onset=3"   # diagnosed_fault 2, 3 steps late
        assert float(mine["stranded_fuel"]) <= 5


def test_a_diagnoser_in_the_loop_through_dds_equals_its_in_process_twin(tmp_path):
    """Our diagnoser node in the graph gives the in-process harness's trials and diagnoses
    (its verdicts, not an oracle's), and a diagnoser of the user's, started by its
    command, serves the controllers on the same contract."""
    tutorial = Path(__file__).resolve().parents[1] / "examples" / "tutorial_diagnoser.py"
    config = tmp_path / "diagnosis.yaml"
    config.write_text(yaml.safe_dump({
        "trials": 3, "seed": 5, "fault_draw": "sequential",
        "faults": ["leak T1", "none", "leak T2 + sensor_stuck T3 onset=2"],
        "conditions": [{"controller": "mpc", "noise": 0.02, "estimator": "kalman",
                        "diagnosis": "diagnoser"},
                       {"controller": "online_rl", "diagnosis": "none"},
                       {"controller": "mpc", "diagnosis": "diagnoser",
                        "diagnoser_command": f"python3 {tutorial}"}]}))
    rows = {}
    for transport, conditions in (("dds", 3), ("in-process", 2)):
        if transport == "in-process":  # a user's node runs only through the graph
            text = yaml.safe_load(config.read_text())
            text["conditions"] = text["conditions"][:2]
            config.write_text(yaml.safe_dump(text))
        out = tmp_path / transport
        result = campaign(config, out, transport=transport)
        assert result.returncode == 0, result.stdout + result.stderr
        evaluate = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)], 300)
        assert evaluate.returncode == 0, evaluate.stderr
        rows[transport] = list(csv.DictReader(open(out / "trials.csv")))
        assert len(rows[transport]) == 3 * conditions
    columns = (*TRANSPORT_FREE, "diagnosed", "detection_step", "isolated", "false_alarm")
    assert [{k: r[k] for k in columns} for r in rows["dds"][:6]] == \
        [{k: r[k] for k in columns} for r in rows["in-process"]]
    ours = rows["dds"][:3]
    assert [r["diagnosed"] for r in ours[:2]] == ["leak T1", "none"]
    assert ours[0]["detection_step"] == "1" and float(ours[0]["diagnosis_ms"]) > 0
    theirs = rows["dds"][6:]
    assert all(r["outcome"] == "completed" and not r["excluded"] for r in theirs)
    assert [r["diagnosed"] for r in theirs[:2]] == ["leak T1", "none"]


def test_a_loop_that_waits_for_the_diagnosers_verdict_through_dds_equals_its_twin(tmp_path):
    """diagnosis_wait through the graph (the controller, the estimator and the prognoser
    each waiting for the verdict on its own measurement) gives the in-process trial, its
    actions, states and prognoses; and the condition after it, which does not wait, is
    set back (its trial is the in-process one without the wait, and differs)."""
    loop = {"controller": "mpc", "noise": 0.02, "estimator": "kalman",
            "diagnosis": "diagnoser", "prognoser": "ours"}
    config = tmp_path / "wait.yaml"
    config.write_text(yaml.safe_dump({"trials": 1, "seed": 3, "faults": ["leak T2"],
                                      "conditions": [loop | {"diagnosis_wait": True}, loop]}))
    found, rows = {}, {}
    for transport in ("in-process", "dds"):
        out = tmp_path / transport
        result = campaign(config, out, jobs=1, transport=transport)
        assert result.returncode == 0, result.stdout + result.stderr
        evaluate = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)], 300)
        assert evaluate.returncode == 0, evaluate.stderr
        rows[transport] = [{k: r[k] for k in (*TRANSPORT_FREE, "diagnosed", "detection_step")}
                           for r in csv.DictReader(open(out / "trials.csv"))]
        found[transport] = [next(iter(recorded_trials(Bag(bag))))
                            for bag in sorted(out.glob("*/bag"))]
    assert rows["dds"] == rows["in-process"]
    assert [r["condition"] for r in rows["dds"]] == [
        "00_mpc_sigma0.02_sensor_rho1_diagnoser_wait_kalman_prognoser",
        "01_mpc_sigma0.02_sensor_rho1_diagnoser_kalman_prognoser"]
    for graph, twin in zip(found["dds"], found["in-process"], strict=True):
        np.testing.assert_array_equal(graph.true_levels, twin.true_levels)
        np.testing.assert_array_equal(graph.decisions[:, 0], twin.decisions[:, 0])
        np.testing.assert_array_equal(graph.prognoses[:, :-1], twin.prognoses[:, :-1])
    waited, plain = found["dds"]
    assert len(waited.prognoses) > 20
    assert not np.array_equal(waited.prognoses[:, :-1], plain.prognoses[:, :-1])
    assert "| our diagnoser, waited for |" in (tmp_path / "dds" / "report.md").read_text()


def test_in_process_refuses_the_conditions_only_the_graph_can_run_naming_each(tmp_path):
    path = tmp_path / "graph_only.yaml"
    path.write_text("conditions:\n  - {controller: mpc}\n  - {controller: mpc, mode: realtime,"
                    " rate: 20}\n  - {command: python3 my_node.py}\n")
    result = campaign(path, tmp_path / "out", transport="in-process")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 2 and not (tmp_path / "out").exists()
    assert lines[0].startswith("campaign: --transport in-process: conditions[1] (")
    assert "realtime (mode: realtime" in lines[0] and lines[0].endswith("(--transport dds)")
    assert "conditions[2]" in lines[1] and "a node of your own (command)" in lines[1]
