"""Test-side nodes that talk to the plant over its topics, and a campaign run and
evaluated the way a user runs one."""
from __future__ import annotations

import csv
import os
import signal
import threading
from pathlib import Path

import numpy as np
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from sensor_msgs.msg import JointState

from c130_bringup.analysis.summary import WALL_CLOCK_COLUMNS
from c130_bringup.graph import processes
from c130_fuel_sim import contract, model, protocol


class Commander(Node):
    """Answers every measurement with ``policy(measured_levels, k)`` in lockstep, where k
    counts the measurements it has answered; ``skip`` lists k it leaves unanswered."""

    def __init__(self, policy, skip=(), **kwargs):
        super().__init__("test_commander", **kwargs)
        self.policy, self.skip = policy, set(skip)
        self.answered = 0
        self.seen: list[tuple[int, np.ndarray]] = []
        self.lock = threading.Lock()
        self.pub = self.create_publisher(JointState, protocol.VALVE_CMD, contract.STREAM_QOS)
        self.sub = self.create_subscription(JointState, protocol.LEVELS, self._on_levels,
                                            contract.STREAM_QOS)

    def _on_levels(self, msg):
        measured = protocol.read_channels(msg, model.TANKS)
        with self.lock:
            k = len(self.seen)
            self.seen.append((protocol.stamp_ns(msg.header.stamp), measured))
        if k in self.skip:
            return
        valves = self.policy(measured, k)
        self.pub.publish(contract.valves_msg(msg.header.stamp, valves, "test_commander"))
        self.answered += 1


class KillAtStep(Node):
    """SIGKILLs the process ``pid()`` names (then: a graph may have replaced it) from this
    reader of the plant's measurements, the moment state ``step`` of trial ``trial`` comes
    (the trial's ``step + 1``-th), once: the kill lands while that trial
    runs whatever the machine's pace, one hop after the plant published the step, where
    each step left takes the graph a round of hops. Reliable and transient local, so a
    reader matched late still counts from the trial's first state."""

    def __init__(self, pid, trial: int, step: int, **kwargs):
        super().__init__("test_killer", **kwargs)
        self.pid, self.trial, self.step = pid, trial, step
        self.seen = 0
        self.killed_at: int | None = None  # the stamp of the state it killed on
        self.sub = self.create_subscription(JointState, protocol.LEVELS, self._on_levels,
                                            contract.COMPLETE_QOS)

    def _on_levels(self, msg):
        found = protocol.trial_of(msg)
        if self.killed_at is not None or found is None or found[1] != self.trial:
            return
        self.seen += 1
        if self.seen == self.step + 1:
            os.kill(self.pid(), signal.SIGKILL)
            self.killed_at = protocol.stamp_ns(msg.header.stamp)


class Publisher(Node):
    """A bare valve-command publisher for sending whatever a test likes."""

    def __init__(self, **kwargs):
        super().__init__("test_publisher", **kwargs)
        self.pub = self.create_publisher(JointState, protocol.VALVE_CMD, contract.STREAM_QOS)
        self.levels: list[JointState] = []
        self.sub = self.create_subscription(JointState, protocol.LEVELS, self.levels.append,
                                            contract.COMPLETE_QOS)


class Collector(Node):
    """Keeps every message of the JointState topics it is given, in arrival order, and
    counts the publishers each reader has matched (ever): on the open, volatile topics a
    message published before its reader matched is never delivered, so a test waits for
    the match itself, not for the graph to list the publisher."""

    def __init__(self, topics=(protocol.DECISIONS, protocol.VALVE_CMD, protocol.VALVES),
                 durable: bool = False, **kwargs):
        """``durable``: read every topic transient local, which only our nodes' writers
        match, but then loses nothing whichever side of a match comes first (a reader's
        match does not mean the writer has matched it: what it sends before is not
        delivered to a volatile reader)."""
        super().__init__("test_collector", **kwargs)
        self.messages: dict[str, list[JointState]] = {topic: [] for topic in topics}
        self.matched: dict[str, int] = {topic: 0 for topic in topics}
        self.subs = [self.create_subscription(
            JointState, topic, self.messages[topic].append,
            contract.COMPLETE_QOS if durable else contract.complete_reader_qos(topic),
            event_callbacks=SubscriptionEventCallbacks(matched=self._on_matched(topic)))
            for topic in topics]

    def _on_matched(self, topic):
        def matched(info):
            self.matched[topic] = info.total_count
        return matched


def processes_mentioning(text: str) -> list[str]:
    """Command lines of live processes that mention ``text`` (a test's tmp_path), this
    test process excepted: what a test would have left behind."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            line = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, ValueError):
            continue
        if text in line and "-m pytest" not in line and "pytest " not in line:
            found.append(f"{proc.name}: {line}")
    return found


def campaign_and_evaluate(config: Path, out: Path, transport: str):
    """``campaign --jobs 2`` of ``config`` into ``out`` through ``transport``, then
    ``evaluate``: the campaign's CompletedProcess."""
    result = processes.run(["ros2", "run", "c130_bringup", "campaign", "--config", str(config),
                            "--out", str(out), "--jobs", "2", "--transport", transport], 900)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    evaluated = processes.run(["ros2", "run", "c130_bringup", "evaluate", str(out)], 300)
    assert evaluated.returncode == 0, evaluated.stderr
    return result


def evaluated_rows(out: Path, table: str = "trials.csv", wall_clock: bool = False) -> list[dict]:
    """``table``'s rows, without the columns the wall clock writes unless ``wall_clock``:
    what two runs of the same trials must agree on."""
    with open(out / table) as read:
        return [{k: v for k, v in row.items() if wall_clock or k not in WALL_CLOCK_COLUMNS}
                for row in csv.DictReader(read)]
