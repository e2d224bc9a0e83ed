"""The live view: the live node and replay --live over the Foxglove WebSocket, read by a
WebSocket client that decodes what it gets with the advertised schemas, and the page in a
real headless browser."""
from __future__ import annotations

import json
import socket
import threading
import time
import urllib.request
from pathlib import Path

import browser
import numpy as np
import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState

from c130_bringup.bags import rosbag2
from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import recorded_trials
from c130_bringup.campaign.in_process import run_condition
from c130_bringup.experiment.conditions import Condition
from c130_bringup.experiment.config import Campaign
from c130_bringup.graph.processes import wait_for
from c130_bringup.graph.trial_client import TrialClient
from c130_bringup.live.client import LiveClient, StalledClient
from c130_bringup.live.server import LIMIT_TOPIC
from c130_fuel_sim import cdr, contract, limit, model, protocol
from graph_helpers import Collector

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = ROOT / "docs" / "foxglove" / "c130.json"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


#: The live node's CPU priority in these tests, which check what it serves, not how it is
#: scheduled (bench/live_view.py measures that): at its default, SCHED_IDLE, it would wait
#: for seconds on a machine whose cores other work keeps busy.
PRIORITY = {"priority": "normal"}


def start_live_graph(launch, session, tmp_path, plant=None, fault=2, recorder=True,
                     controller=True):
    """Recorder, live node, plant, fault injector and MPC (``controller=False``: the test
    has its own): the trial client, the nodes by role and the ports of the live node."""
    ports = {"port": free_port(), "http_port": free_port()}
    nodes = {}
    if recorder:
        nodes["recorder"] = launch("c130_bringup", "recorder", {"bag": str(tmp_path / "bag")})
    live = nodes["live"] = launch("c130_bringup", "live", {**ports, **PRIORITY})
    launch("c130_fuel_sim", "plant", {"autostart": False, **(plant or {})})
    launch("c130_fuel_sim", "fault_injector", {"fault": fault})
    if controller:
        launch("c130_ftc_controllers", "mpc")
    client = session.add(TrialClient)
    client.wait_ready()
    assert wait_for(lambda: client.count_publishers(protocol.VALVE_CMD) > 0, 20.0)
    assert wait_for(lambda: reads(client, "live", protocol.TRIAL_EVENTS), 20.0), live.output()
    if recorder:
        assert wait_for(lambda: all(reads(client, "recorder", t) for t in contract.TOPICS), 20.0)
    return client, nodes, ports


def reads(node, name: str, topic: str) -> bool:
    return any(info.node_name == name for info in node.get_subscriptions_info_by_topic(topic))


def receive_until(client: LiveClient, done, timeout: float, required: bool = True) -> list:
    """Every message until ``done(received)`` holds, within ``timeout`` seconds (what came
    by then if not ``required``)."""
    received, deadline = [], time.monotonic() + timeout
    while not done(received):
        left = deadline - time.monotonic()
        if left <= 0:
            assert not required, f"gave up after {len(received)} messages"
            return received
        item = client.receive(min(left, 0.5))
        if item is not None:
            received.append(item)
    return received


#: The plant's state topics (the measurement and the truth), one message each a step.
STATE_TOPICS = (protocol.LEVELS, protocol.TRUE_LEVELS)


def trial_event(item, kind: str, trial: int):
    if item.topic != protocol.TRIAL_EVENTS:
        return None
    values = protocol.find_status(item.message, protocol.TRIAL_STATUS)
    return values if values and values[""] == kind and values["trial"] == str(trial) else None


class HeldController(Node):
    """Answers the plant's measurements with every valve open, in lockstep, but none from
    ``held`` on until the test releases them one by one: it holds a trial at a step for as
    long as the test needs (the plant's ``command_timeout`` longer still)."""

    def __init__(self, held: int, **kwargs):
        super().__init__("test_controller", **kwargs)
        self.lock = threading.Lock()
        self.stamps = []  # every measurement's, in order
        self.held, self.answered = held, 0
        self.pub = self.create_publisher(JointState, protocol.VALVE_CMD, contract.STREAM_QOS)
        self.sub = self.create_subscription(JointState, protocol.LEVELS, self._on_levels,
                                            contract.STREAM_QOS)

    def _on_levels(self, msg):
        with self.lock:
            self.stamps.append(msg.header.stamp)
            self._answer()

    def waiting_at(self) -> int:
        """The measurement held now (-1: none has come that it holds)."""
        with self.lock:
            return self.held if len(self.stamps) > self.held else -1

    def release(self) -> None:
        """Answer the measurement held now: the plant steps to the next, which is held."""
        with self.lock:
            self.held += 1
            self._answer()

    def _answer(self) -> None:
        while self.answered < min(len(self.stamps), self.held):
            self.pub.publish(contract.valves_msg(self.stamps[self.answered], np.ones(6),
                                                 "test_controller"))
            self.answered += 1


def test_a_client_that_joins_mid_trial_gets_its_start_and_the_values_the_recorder_wrote(
        launch, session, tmp_path):
    """The trial is held at step 5 while a viewer joins. The live node reads the streams
    only from then on (its new readers match in their own time), so each step after waits
    for the viewer to be sent the state before, a second each until the first comes: the
    viewer joins mid-trial and is sent the rest of it, whatever the machine's pace."""
    controller = session.add(HeldController, held=5)
    client, nodes, ports = start_live_graph(launch, session, tmp_path,
                                            {"command_timeout": 600.0}, controller=False)
    assert wait_for(lambda: controller.pub.get_subscription_count()
                    and client.command_publishers() > 0, 20.0), client.diagnostics
    trial = int(client.start_trial()["trial"])
    assert wait_for(lambda: controller.waiting_at() == 5, 20.0)
    topics = (protocol.LEVELS, protocol.TRUE_LEVELS, protocol.TRIAL_EVENTS)

    def counts(items) -> list[int]:
        return [sum(i.topic == topic for i in items) for topic in STATE_TOPICS]

    def finished(items) -> bool:  # the end event, and the final state on both topics
        ended = next((i for i in items if trial_event(i, "ended", trial)), None)
        return ended is not None and sum(i.topic in STATE_TOPICS and stamp(i.message) ==
                                         stamp(ended.message) for i in items) == 2
    with LiveClient(f"ws://127.0.0.1:{ports['port']}") as viewer:
        viewer.subscribe(topics)
        received = receive_until(
            viewer, lambda got: any(trial_event(i, "started", trial) for i in got), 30.0)
        while not finished(received):
            assert controller.held < 100, "the trial ended, and the viewer was not sent it"
            both = all(counts(received))  # each state topic has come: its reader matched
            controller.release()
            received += receive_until(
                viewer, lambda got, so_far=tuple(received): all(counts(got)) or finished(
                    [*so_far, *got]), 30.0 if both else 1.0, required=both)
        channels = {topic: viewer.channels[topic] for topic in topics}
    client.wait_trial_end(trial, 10.0)
    nodes["recorder"].stop()  # the bag finished

    bag = Bag(tmp_path / "bag")
    recorded = {(m.topic, stamp(m.message)): m.message for m in bag.messages(topics)}
    schemas = {s.name: s.data.decode() for s in bag._schemas.values()}
    for topic, channel in channels.items():  # the schema the bag stores, the bytes untouched
        assert (channel["encoding"], channel["schemaEncoding"]) == ("cdr", "ros2msg")
        assert channel["schema"] == schemas[channel["schemaName"]] == \
            rosbag2.message_definition(protocol.TOPIC_TYPES[topic])
    levels = [i for i in received if i.topic in STATE_TOPICS]
    states = sorted(s for topic, s in recorded if topic == protocol.TRUE_LEVELS)
    assert len(levels) >= 10
    for topic in STATE_TOPICS:  # mid-trial, after the step it was held at; then to its end
        sent = [stamp(i.message) for i in levels if i.topic == topic]
        assert sent[0] > states[5] and sent == states[states.index(sent[0]):], topic
    for item in levels:
        written = recorded[(item.topic, stamp(item.message))]
        assert item.log_time_ns == stamp(item.message)  # logged at its sim time
        assert item.message.header.frame_id == written.header.frame_id
        assert list(item.message.name) == list(written.name) == list(model.TANKS)
        assert list(item.message.position) == list(written.position)
    events = [i for i in received if i.topic == protocol.TRIAL_EVENTS]
    started = next(i for i in events if trial_event(i, "started", trial))  # sent again
    ended = next(i for i in events if trial_event(i, "ended", trial))
    for item in (started, ended):
        written = recorded[(protocol.TRIAL_EVENTS, stamp(item.message))]
        assert protocol.find_status(item.message, protocol.TRIAL_STATUS) == \
            protocol.find_status(written, protocol.TRIAL_STATUS)


def stamp(message) -> int:
    return protocol.stamp_ns(message.header.stamp)


def test_a_client_after_the_trial_is_sent_its_events_the_diagnosis_and_the_best_achievable(
        launch, session, tmp_path):
    fault = 5
    client, _, ports = start_live_graph(launch, session, tmp_path, fault=fault, recorder=False)
    trial = int(client.start_trial()["trial"])
    client.wait_trial_end(trial, 30.0)
    topics = (protocol.TRIAL_EVENTS, protocol.DIAGNOSIS, protocol.LEAK, LIMIT_TOPIC)
    with LiveClient(f"ws://127.0.0.1:{ports['port']}") as viewer:
        viewer.subscribe(topics)

        def complete(got):
            return ({i.topic for i in got} >= set(topics)
                    and any(trial_event(i, "started", trial) for i in got)
                    and any(trial_event(i, "ended", trial) for i in got))
        received = receive_until(viewer, complete, 60.0)
    by_topic = {i.topic: i for i in received}
    diagnosis = protocol.find_status(by_topic[protocol.DIAGNOSIS].message,
                                     protocol.DIAGNOSIS_STATUS)
    assert (diagnosis["fault"], diagnosis["tank"]) == (str(fault), model.TANKS[fault - 1])
    best = by_topic[LIMIT_TOPIC].message
    expected = limit.search(fault, beam=best["beam"])
    assert (best["trial"], best["fault"], best["available"]) == (trial, "leak T3", True)
    assert (best["max_imbalance"], best["total_imbalance"]) == \
        (expected.max_imbalance, expected.total_imbalance)
    assert best["imbalance"] == pytest.approx(
        model.imbalance(limit.replay(fault, expected.actions)).tolist())


def test_a_stalled_client_holds_up_neither_lockstep_trials_nor_another_client(
        launch, session, tmp_path):
    client, nodes, ports = start_live_graph(launch, session, tmp_path, recorder=False)
    stalled = StalledClient("127.0.0.1", ports["port"])  # every topic, never read again
    assert len(stalled.subscribed) == len(protocol.CONTRACT_TOPICS) + 1  # and the limit's
    with LiveClient(f"ws://127.0.0.1:{ports['port']}") as viewer:
        viewer.subscribe([protocol.TRUE_LEVELS])
        assert wait_for(lambda: reads(client, "live", protocol.LEVELS), 20.0)
        for _ in range(4):  # the viewer reads nothing meanwhile: it falls behind too
            trial = int(client.start_trial()["trial"])
            ended = client.wait_trial_end(trial, 30.0)
            assert (ended["outcome"], ended["missed_deadlines"]) == ("completed", "0")
        received = receive_until(viewer, lambda got: any(
            protocol.trial_of(i.message) == ("", trial) for i in got), 30.0)
    stalled.close()
    assert nodes["live"].poll() is None
    assert all(i.topic == protocol.TRUE_LEVELS for i in received)


@pytest.mark.skipif(not browser.available(), reason="no chromium at /usr/bin/chromium "
                    "(apt-get install chromium; .ci/run installs it)")
def test_the_page_shows_the_levels_the_plant_published_across_trials_and_a_reconnect(
        launch, session, tmp_path):
    client, nodes, ports = start_live_graph(launch, session, tmp_path,
                                            {"mode": "realtime", "rate": 10.0}, recorder=False)
    live = nodes["live"]
    measured = session.add(Collector, topics=(protocol.LEVELS,), durable=True)
    with browser.Chromium(f"http://127.0.0.1:{ports['http_port']}/", tmp_path) as page:
        assert wait_for(lambda: page.evaluate("document.body.dataset.connected") == "true", 30.0)
        for round_ in range(3):
            if round_ == 2:  # a reconnect: the live node goes, a new one takes its ports
                live.stop()
                assert wait_for(lambda: page.evaluate("document.body.dataset.connected")
                                == "false", 20.0)
                live = launch("c130_bringup", "live", {**ports, **PRIORITY})
                assert wait_for(lambda: reads(client, "live", protocol.TRIAL_EVENTS), 20.0)
                assert wait_for(lambda: page.evaluate("document.body.dataset.connected")
                                == "true", 30.0)
                assert wait_for(lambda: reads(client, "live", protocol.TRUE_LEVELS), 20.0)
            trial = int(client.start_trial()["trial"])
            assert wait_for(lambda trial=trial: shown(page)["trial"] == str(trial)
                            and shown(page)["state"] == "running"
                            and all(shown(page)["true"].values()), 30.0), shown(page)
            assert wait_for(lambda: len(client.true_levels) >= 8, 30.0)
            view = shown(page)
            plant_measured = {stamp(m): m.position for m in measured.messages[protocol.LEVELS]}
            for tank, (text, ns) in view["true"].items():
                published = client.true_levels[int(ns)][model.TANKS.index(tank)]
                assert abs(float(text) - published) <= 0.005 + 1e-9, (tank, text, published)
            for tank, (text, ns) in view["measured"].items():
                published = plant_measured[int(ns)][model.TANKS.index(tank)]
                assert abs(float(text) - published) <= 0.005 + 1e-9, (tank, text, published)
            if round_ == 0:
                shot = page.screenshot(tmp_path / "live-page.png")
                print(f"screenshot: {shot}")
            client.wait_trial_end(trial, 30.0)
            assert wait_for(lambda: shown(page)["state"].startswith("completed"), 20.0)
        shot = page.screenshot(tmp_path / "live-page-after-reconnect.png")
        print(f"screenshot: {shot}")


def shown(page) -> dict:
    """What the page shows: the trial, its state, and each tank's true and measured level
    as (text, stamp in ns of the message it came from)."""
    tanks = json.dumps(list(model.TANKS))
    return page.evaluate("""(() => {
        const levels = (kind) => Object.fromEntries(
            TANKS.map((t) => { const e = document.getElementById(`level-${kind}-${t}`);
                            return [t, e.dataset.stampNs ? [e.textContent, e.dataset.stampNs]
                                                        : null]; }));
        return {trial: document.getElementById("trial-number").textContent,
                state: document.getElementById("trial-state").textContent,
                true: levels("true"), measured: levels("measured")};
    })()""".replace("TANKS", tanks))


def test_replay_live_serves_a_bag_at_its_sim_time_with_its_best_achievable(commands, tmp_path):
    campaign = Campaign((Condition(0, "all_open", trials=2),), faults=(2, 6),
                        fault_draw="sequential")
    run_condition(campaign, campaign.conditions[0], tmp_path / "bag", identity={})
    port, http_port = free_port(), free_port()
    began = time.monotonic()
    replay = commands(["ros2", "run", "c130_bringup", "replay", str(tmp_path / "bag"), "--live",
                       "--rate", "10", "--port", str(port), "--http-port", str(http_port),
                       "--linger", "60"])
    assert wait_for(lambda: port_open(port) or replay.poll() is not None, 30.0)
    recorded = {stamp(m.message): m.message for m in Bag(tmp_path / "bag").messages(
        [protocol.TRUE_LEVELS])}
    last = max(recorded)
    with LiveClient(f"ws://127.0.0.1:{port}") as viewer:
        viewer.subscribe([protocol.TRUE_LEVELS, LIMIT_TOPIC])
        received = receive_until(viewer, lambda got: any(
            i.topic == protocol.TRUE_LEVELS and stamp(i.message) == last for i in got)
            and any(i.topic == LIMIT_TOPIC for i in got), 60.0)
    levels = [i for i in received if i.topic == protocol.TRUE_LEVELS]
    assert len(levels) >= 20
    for item in levels:
        assert item.log_time_ns == stamp(item.message)
        assert list(item.message.position) == list(recorded[stamp(item.message)].position)
    faults = {i.message["fault"] for i in received if i.topic == LIMIT_TOPIC}
    assert faults <= {"leak T2", "leak T4"} and faults
    # spaced by sim time: 10 sim seconds a wall second
    sim_span_s = (last - min(recorded)) / 1e9
    assert time.monotonic() - began >= 0.8 * sim_span_s / 10


def port_open(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def test_an_invalid_parameter_stops_the_live_node_naming_it(launch):
    wrong = launch("c130_bringup", "live", {"topics": ["/fuel/levels", "/nope"],
                                            "port": free_port(), "http_port": free_port()})
    assert wait_for(lambda: wrong.poll() is not None, 20.0)
    assert wrong.poll() == 2 and "parameter 'topics'" in wrong.output()
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = launch("c130_bringup", "live", {"port": taken.getsockname()[1],
                                               "http_port": free_port()})
        assert wait_for(lambda: busy.poll() is not None, 20.0)
    assert busy.poll() == 2 and "parameter 'port'" in busy.output()


# --- the layout ------------------------------------------------------------------------------
PANEL_TYPES = {"Plot", "StateTransitions", "DiagnosticSummary", "DiagnosticStatusPanel",
               "RawMessages", "Indicator", "Gauge", "Table"}


def message_paths(config: dict) -> list[str]:
    """Every topic path a panel's configuration names."""
    found = [p["value"] for p in config.get("paths", []) if isinstance(p.get("value"), str)]
    found += [config[key] for key in ("topicToRender", "topicPath", "path")
              if isinstance(config.get(key), str)]
    return found


def mosaic_leaves(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return mosaic_leaves(node["first"]) + mosaic_leaves(node["second"])


def test_the_layout_parses_and_every_topic_path_in_it_is_in_the_contract():
    layout = json.loads(LAYOUT.read_text())
    # what Lichtblick's import checks (validateLayoutData), and Foxglove's format alike
    assert isinstance(layout["configById"], dict) and isinstance(layout["globalVariables"], dict)
    assert isinstance(layout["playbackConfig"]["speed"], (int, float))
    assert isinstance(layout.get("userNodes", {}), dict)
    leaves = mosaic_leaves(layout["layout"])
    assert sorted(leaves) == sorted(layout["configById"])
    paths = []
    for panel, config in layout["configById"].items():
        assert panel.split("!")[0] in PANEL_TYPES, panel
        # a title for both apps: Foxglove's key and Lichtblick's
        assert config["foxglovePanelTitle"] == config["lichtblickPanelTitle"] != ""
        paths += message_paths(config)
    assert paths
    for path in paths:
        topic = path.split(".")[0].split("{")[0]
        assert topic in protocol.CONTRACT_TOPICS, path
    kinds = {p.split("!")[0] for p in layout["configById"]}
    assert {"Plot", "StateTransitions", "DiagnosticSummary"} <= kinds


def test_bringup_live_runs_realtime_trials_and_serves_the_page_meanwhile(commands, domain_id,
                                                                       tmp_path):
    port, http_port = free_port(), free_port()
    run = commands(["ros2", "run", "c130_bringup", "bringup", "--controller", "all_open",
                    "--fault", "4", "--live", "--rate", "10", "--trials", "2", "--port",
                    str(port), "--http-port", str(http_port), "--bag", str(tmp_path / "bag")],
                   env={"ROS_DOMAIN_ID": str(domain_id)})
    page = config = None
    deadline = time.monotonic() + 60
    while page is None and run.poll() is None and time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{http_port}/", timeout=10) as got:
                page = got.read().decode()
            with urllib.request.urlopen(f"http://127.0.0.1:{http_port}/config.json",
                                        timeout=10) as got:
                config = json.load(got)
        except OSError:
            time.sleep(0.2)
    out, err = run.communicate(timeout=120)
    assert run.returncode == 0, err
    assert "C-130 fuel system" in page and config == {"ws_port": port}
    assert f"http://127.0.0.1:{http_port}/" in out
    assert out.count(", completed") == 2
    started = [t.started for t in recorded_trials(Bag(tmp_path / "bag"))]
    assert [(s["mode"], s["fault"]) for s in started] == [("realtime", "4")] * 2


def test_the_view_reads_a_trial_events_kind_and_a_states_frame_without_decoding():
    from rclpy.serialization import serialize_message
    for frame, name, event in (("", "trial", "started"), ("x" * 7, "trial", "ended"),
                               ("abc", "plant", "commands rejected")):
        msg = contract.status_array(12_000_000_000, name, event,
                                    {"run": "started", "trial": 3})
        msg.header.frame_id = frame
        assert cdr.first_status(serialize_message(msg)) == (name, event)
    state = contract.levels_msg(contract.sim_time(5, 1.0), [1.0] * 6, "trial 4 of run")
    assert cdr.frame_id(serialize_message(state)) == b"trial 4 of run"
