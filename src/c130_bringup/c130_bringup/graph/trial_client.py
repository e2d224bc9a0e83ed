"""Running trials of a live graph from outside it, over DDS: what the demo, the
topic-level tests and the campaigns use to start a trial and collect what it published.
"""
from __future__ import annotations

import functools
import threading
import time
from contextlib import contextmanager

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.client import Client
from rclpy.context import Context
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from c130_bringup.graph.processes import wait_for
from c130_fuel_sim import cdr, contract, model, protocol
from c130_fuel_sim.rclpy_internals import BatchedSpin

#: The outputs of the nodes that follow the plant step by step (the estimator, the
#: diagnoser, the prognoser), with their types: each says something of every measurement,
#: stamped as it is, and answers no command, so the plant waits for none of them.
FOLLOWED = {protocol.ESTIMATED_LEVELS: JointState, protocol.DIAGNOSIS: DiagnosticArray,
            protocol.PROGNOSIS: JointState}


class TrialError(RuntimeError):
    """The graph did not do what a trial needs in time."""


class RosSession:
    """A private rclpy context whose nodes spin in a daemon thread, batched as our nodes
    spin (``BatchedSpin``: a service call answers in about a millisecond, where the
    executor's extra passes made it 3-4 ms of every trial restart)."""

    def __init__(self, domain_id: int):
        self.context = Context()
        rclpy.init(args=[], context=self.context, domain_id=domain_id)
        self.nodes: list[Node] = []
        self.unspun: list[Node] = []
        self.spin = BatchedSpin(self.nodes, context=self.context)
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self.stopping.is_set() and self.context.ok():
            self.spin(0.05)

    def add(self, node_class, spin: bool = True, **kwargs):
        """Create ``node_class(context=..., **kwargs)`` and spin it (``spin=False``: a node
        whose readers only keep what DDS delivers, for the owner to take); returns it."""
        node = node_class(context=self.context, **kwargs)
        (self.nodes if spin else self.unspun).append(node)
        return node

    def close(self) -> None:
        """In order: the spinning thread, the context, the nodes."""
        self.stopping.set()
        self.thread.join(timeout=5)
        self.spin.shutdown()
        self.context.try_shutdown()
        for node in self.nodes + self.unspun:
            node.destroy_node()


@contextmanager
def ros_session(domain_id: int):
    session = RosSession(domain_id)
    try:
        yield session
    finally:
        session.close()


class LatestStamp(Node):
    """The newest /clock stamp (the plant's latest step), kept by DDS in a reader that
    nobody waits on (never spun: ``RosSession.add(..., spin=False)``): a graph reads it
    only when a node has died, to start its replacement after it, and waking for every
    step would cost the graph's process CPU at every step."""

    def __init__(self, node_name: str = "latest_stamp", **kwargs):
        super().__init__(node_name, start_parameter_services=False, enable_rosout=False,
                         **kwargs)
        self.reader = self.create_subscription(
            Clock, protocol.CLOCK, lambda _: None, contract.NEWEST_QOS)
        self.latest_ns = -1

    def read(self) -> int:
        """The newest stamp delivered so far (-1: none)."""
        with self.reader.handle:
            while (taken := self.reader.handle.take_message(Clock, False)) is not None:
                self.latest_ns = max(self.latest_ns, protocol.stamp_ns(taken[0].clock))
        return self.latest_ns


class TrialClient(Node):
    """Watches the plant's streams and starts trials through the reset services."""

    def __init__(self, plant: str = "/plant", injector: str = "/fault_injector",
                 node_name: str = "trial_client", collect_levels: bool = True, **kwargs):
        """``collect_levels=False``: no true levels (``trial_levels`` is then empty), the
        end events' metrics only; a campaign's client, so that it costs no CPU per step."""
        super().__init__(node_name, **kwargs)
        self.collect_levels = collect_levels
        # Callbacks notify what they change, so a wait ends the moment it may (no polling:
        # a trial restart is a few such waits).
        self._lock = threading.Condition(threading.RLock())
        self.true_levels: dict[int, np.ndarray] = {}
        self.events: list[dict[str, str]] = []
        self.run: str | None = None
        """The plant's run whose events are collected (None: any, until ``new_run``)."""
        self.diagnostics: dict[str, str] = {}
        self.plant_status: dict[int, dict[str, str]] = {}
        """Each plant process's last status, by pid (a plant that replaces a dead one
        counts its matches from 0)."""
        self.latest_ns = -1  # the newest event stamp seen
        self.controller_errors: dict[tuple[str, int], str] = {}
        """Why the controller refused a trial, by (run, trial): a restarted controller may
        refuse a trial of an earlier run it learns of from the events' history."""
        self.controller_links: dict[int, dict[str, str]] = {}
        """What our controller processes (by pid) last said of their writers' readers."""
        self.recorder: dict[str, str] = {}
        self.recorder_status: dict[int, dict[str, str]] = {}  # the same, by pid
        self.announced_scenario = -1
        self.armed_scenario = -1
        self.used_scenarios: set[int] = set()
        self.said_ns = dict.fromkeys(FOLLOWED, -1)
        """The newest stamp each follower's output topic has carried (``wait_said``)."""
        # raw: only the stamp is read (not among the streams ``wait_ready`` waits for:
        # most graphs have no follower)
        self._followed = [self.create_subscription(
            msg_type, topic, functools.partial(self._on_said, topic), contract.STREAM_QOS,
            raw=True) for topic, msg_type in FOLLOWED.items()]
        self._subs = [
            *([self.create_subscription(JointState, protocol.TRUE_LEVELS, self._on_levels,
                                        contract.COMPLETE_QOS)] if collect_levels else []),
            self.create_subscription(DiagnosticArray, protocol.TRIAL_EVENTS, self._on_event,
                                     contract.COMPLETE_QOS),
            # Transient local: the plant's and recorder's statuses are state, sent once. Any
            # other node's volatile /diagnostics publisher is refused, silently: not ours.
            self.create_subscription(DiagnosticArray, protocol.DIAGNOSTICS,
                                     self._on_diagnostics, contract.COMPLETE_QOS,
                                     event_callbacks=SubscriptionEventCallbacks(
                                         incompatible_qos=lambda _: None)),
            self.create_subscription(DiagnosticArray, protocol.LEAK, self._on_leak,
                                     contract.NEWEST_QOS),
        ]
        self._parameter_clients: dict[str, Client] = {}
        self.reset_client = self.create_client(Trigger, f"{plant}/reset")
        self.scenario_client = self.create_client(Trigger, f"{injector}/next_scenario")

    def _on_levels(self, msg):
        with self._changing():
            self.true_levels[protocol.stamp_ns(msg.header.stamp)] = \
                protocol.read_channels(msg, model.TANKS)

    def _on_said(self, topic: str, data: bytes) -> None:
        try:
            stamp = cdr.stamp_ns(data)
        except cdr.CdrError:
            return  # not a follower's word on any measurement
        with self._changing():
            self.said_ns[topic] = max(self.said_ns[topic], stamp)

    def wait_said(self, topic: str, stamp_ns: int, timeout: float) -> bool:
        """Until the follower output ``topic`` (a key of ``FOLLOWED``) has carried its word
        on the measurement stamped ``stamp_ns`` (or a later one); False if not within
        ``timeout``."""
        return self._wait(lambda: self.said_ns[topic] >= stamp_ns, timeout)

    def _on_event(self, msg):
        values = protocol.find_status(msg, protocol.TRIAL_STATUS)
        if values is not None:
            values["stamp_ns"] = str(protocol.stamp_ns(msg.header.stamp))
            if self.run is not None and values.get("run", "") != self.run:
                # an earlier run's: a trial its controller refused ends (aborted) only
                # when the next run's first trial starts, and its number may come again
                return
            with self._changing():
                self.events.append(values)
                self.latest_ns = max(self.latest_ns, int(values["stamp_ns"]))
                if values[""] == protocol.TRIAL_STARTED:
                    self.used_scenarios.add(int(values["scenario_id"]))

    def _on_diagnostics(self, msg):
        values = protocol.find_status(msg, "plant")
        if values is not None:
            with self._changing():
                self.diagnostics = values
                self.plant_status[int(values.get("pid", 0))] = values
                self.armed_scenario = int(values["armed_scenario_id"])
        recorder = protocol.find_status(msg, protocol.RECORDER_STATUS)
        if recorder is not None:
            with self._changing():
                self.recorder = recorder
                self.recorder_status[int(recorder.get("pid", 0))] = recorder
        controller = protocol.find_status(msg, protocol.CONTROLLER_STATUS)
        if controller is not None and "trial" in controller:  # a refusal
            with self._changing():
                self.controller_errors[(controller.get("run", ""), int(controller["trial"]))] = \
                    controller[""]
        elif controller is not None and "pid" in controller:  # its writers' links
            with self._changing():
                self.controller_links[int(controller["pid"])] = controller

    def command_publishers(self) -> int:
        """Command publishers matched by the plant's reader now, as it last said."""
        with self._lock:
            return int(self.diagnostics.get("command_publishers", 0))

    def command_matches(self, pid: int | None = None) -> int:
        """Matches the plant's command reader has ever made: one more for every new
        publisher, even if an old one was dropped meanwhile; of the plant process ``pid``
        (0 before it has said anything), or as the last status said."""
        with self._lock:
            status = self.diagnostics if pid is None else self.plant_status.get(pid, {})
            return int(status.get("command_matches", 0))

    def latest_event_ns(self) -> int:
        """The newest stamp of a trial event seen (-1: none)."""
        with self._lock:
            return self.latest_ns

    def controller_readers(self, pid: int) -> tuple[int, int]:
        """The readers the command and decision writers of our controller process ``pid``
        have matched, as it last said ((0, 0) before it has said anything)."""
        with self._lock:
            links = self.controller_links.get(pid, {})
            return int(links.get("command_readers", 0)), int(links.get("decision_readers", 0))

    def controller_matches(self, pid: int) -> tuple[int, int]:
        """The matches ever made by the command and decision writers of our controller
        process ``pid``, as it last said ((0, 0) before it has said anything)."""
        with self._lock:
            links = self.controller_links.get(pid, {})
            return int(links.get("command_matches", 0)), int(links.get("decision_matches", 0))

    def _recorder(self, pid: int | None) -> dict[str, str]:
        return self.recorder if pid is None else self.recorder_status.get(pid, {})

    def recorder_matches(self, topic: str, pid: int | None = None) -> int:
        """Matches the recorder's reader of ``topic`` has ever made, as the recorder process
        ``pid`` (or the last status) said."""
        with self._lock:
            return int(self._recorder(pid).get(topic, 0))

    def recorder_flushed_ns(self, pid: int | None = None) -> int:
        """The stamp of the last trial end the recorder has written whole, as the recorder
        process ``pid`` (or the last status) said."""
        with self._lock:
            return int(self._recorder(pid).get("flushed_ns", -1))

    def recorder_bag(self) -> str:
        with self._lock:
            return self.recorder.get("bag", "")

    def set_remote_parameters(self, node: str, values: dict, table,
                              timeout: float = 10.0) -> None:
        """Set ``values`` on another node, ``node``, at once (all or none), typed as its
        parameter table declares them; TrialError saying why when the node refuses. (rclpy's
        own ``set_parameters`` sets this node's.)"""
        client = self.parameter_service(node, timeout)
        by_name = {p.name: p for p in table}
        request = SetParametersAtomically.Request(parameters=[
            Parameter(name, value=by_name[name].coerce(value)).to_parameter_msg()
            for name, value in values.items()])
        result = self._call(client, request, timeout).result
        if not result.successful:
            raise TrialError(f"{node} refused its parameters: {result.reason}")

    def parameter_service(self, node: str, timeout: float = 10.0):
        """A client of ``node``'s set_parameters_atomically, once the service is there (a
        new process's services take a while to be discovered); TrialError if it is not."""
        client = self._parameter_clients.get(node)
        if client is None:
            client = self._parameter_clients[node] = self.create_client(
                SetParametersAtomically, f"/{node}/set_parameters_atomically")
        if not client.wait_for_service(timeout_sec=timeout):
            raise TrialError(f"service {client.srv_name} is not available")
        return client

    def new_run(self, run: str) -> None:
        """Forget every trial collected, and collect ``run``'s only: the plant numbers the
        next run's trials from 0 again."""
        with self._lock:
            self.events, self.true_levels, self.controller_errors = [], {}, {}
            self.run = run

    def controller_error(self, run: str, trial: int) -> str | None:
        """Why the controller refused ``trial``, if it did."""
        with self._lock:
            return self.controller_errors.get((run, trial))

    def _on_leak(self, msg):
        values = protocol.find_status(msg, protocol.LEAK_STATUS)
        if values is not None:
            with self._changing():
                self.announced_scenario = int(values["scenario_id"])

    @contextmanager
    def _changing(self):
        with self._lock:
            yield
            self._lock.notify_all()

    def _notify(self, *_) -> None:
        with self._changing():
            pass

    def _wait(self, predicate, timeout: float) -> bool:
        with self._lock:
            return self._lock.wait_for(predicate, timeout)

    def _send(self, client, request, timeout: float):
        """The request's future, which wakes our waits when it completes."""
        if not client.wait_for_service(timeout_sec=timeout):
            raise TrialError(f"service {client.srv_name} is not available")
        future = client.call_async(request)
        future.add_done_callback(self._notify)
        return future

    def _call(self, client, request, timeout: float):
        future = self._send(client, request, timeout)
        if not self._wait(future.done, timeout):
            raise TrialError(f"service {client.srv_name} did not answer in {timeout} s")
        return future.result()

    def wait_ready(self, timeout: float = 20.0, abandon=lambda: False) -> None:
        """Until every stream is matched, both services answer and a scenario is announced;
        TrialError when ``timeout`` passes, or at once once ``abandon()`` (a node died)."""
        deadline = time.monotonic() + timeout
        if not wait_for(lambda: all(sub.get_publisher_count() > 0 for sub in self._subs)
                        or abandon(), timeout):
            raise TrialError("the plant's and fault injector's topics did not appear")
        for client in (self.reset_client, self.scenario_client):
            while not client.wait_for_service(timeout_sec=0.1):
                if abandon() or time.monotonic() > deadline:
                    raise TrialError(f"service {client.srv_name} did not appear")
        while not self._wait(lambda: self.announced_scenario >= 0, 0.1):
            if abandon() or time.monotonic() > deadline:
                raise TrialError(f"no scenario on {protocol.LEAK}")
        if abandon():
            raise TrialError("a node died while the graph started")

    def event(self, kind: str, trial: int) -> dict[str, str] | None:
        """The event of ``trial``'s latest start: a trial run again ends its earlier start
        as aborted (or not at all, when its plant died), under the same number."""
        with self._lock:
            starts = [values for values in self.events if values[""] == protocol.TRIAL_STARTED
                      and int(values["trial"]) == trial]
            since = max((int(values["stamp_ns"]) for values in starts), default=-1)
            return self._find_event(lambda values: values[""] == kind
                                    and int(values["trial"]) == trial
                                    and int(values["stamp_ns"]) >= since)

    def _find_event(self, matches) -> dict[str, str] | None:
        with self._lock:
            return next((values for values in self.events if matches(values)), None)

    def start_trial(self, timeout: float = 10.0) -> dict[str, str]:
        """Start a trial on a scenario no trial has used yet, once the plant has armed it;
        returns the trial-started event. Each scenario the injector announces (its first
        at start-up, then one per ~/next_scenario) serves exactly one trial.

        What it waits for are the effects, never the services' answers: the announcement
        (the injector answers after it), the plant's arming, and the start event (the plant
        publishes it first, then the trial's first state, then answers), or a refusal.
        Each answer waited for added a handler's tail and a hop to every restart."""
        if self.announced_scenario < 0 or self.announced_scenario in self.used_scenarios:
            previous = self.announced_scenario
            self._send(self.scenario_client, Trigger.Request(), timeout)
            if not self._wait(lambda: self.announced_scenario > previous, timeout):
                raise TrialError("the fault injector announced no new scenario")
        if not self._wait(lambda: self.armed_scenario == self.announced_scenario, timeout):
            raise TrialError(f"the plant did not arm scenario {self.announced_scenario}")
        scenario = self.announced_scenario
        reset = self._send(self.reset_client, Trigger.Request(), timeout)

        def started():  # the trial of our scenario: its number comes from the event's fields
            return self._find_event(lambda values: values[""] == protocol.TRIAL_STARTED
                                    and int(values["scenario_id"]) == scenario)

        def refused() -> bool:
            return reset.done() and not reset.result().success
        if not self._wait(lambda: started() is not None or refused(), timeout):
            raise TrialError(f"no start event for scenario {scenario}")
        if started() is None:
            raise TrialError(f"reset refused: {reset.result().message}")
        return started()

    def wait_trial_end(self, trial: int, timeout: float) -> dict[str, str]:
        """The trial's end event, once every true-level message of the trial has arrived
        (when the client collects them)."""
        def complete():
            ended = self.event(protocol.TRIAL_ENDED, trial)
            return ended is not None and (not self.collect_levels or len(
                self.trial_levels(trial)) == int(ended["steps"]) + 1)
        if not self._wait(complete, timeout):
            ended = self.event(protocol.TRIAL_ENDED, trial)
            state = (f"ended after {ended['steps']} steps" if ended else "no end event") + \
                f", {len(self.trial_levels(trial))} true-level messages"
            raise TrialError(f"trial {trial} did not end within {timeout} s ({state})")
        ended = self.event(protocol.TRIAL_ENDED, trial)
        # complete() saw it; only new_run and forget_before drop events, between trials
        assert ended is not None
        return ended

    def forget_before(self, trial: int) -> None:
        """Drop what was collected of earlier trials: a long campaign's client stays flat."""
        started = self.event(protocol.TRIAL_STARTED, trial)
        if started is None:
            return
        first = int(started["stamp_ns"])
        with self._lock:
            self.events = [e for e in self.events if int(e["trial"]) >= trial]
            self.true_levels = {s: v for s, v in self.true_levels.items() if s >= first}
            self.controller_errors = {(run, t): e for (run, t), e
                                      in self.controller_errors.items() if t >= trial}

    def trial_levels(self, trial: int) -> np.ndarray:
        """True levels of ``trial`` from its initial state on, in step order."""
        started = self.event(protocol.TRIAL_STARTED, trial)
        ended = self.event(protocol.TRIAL_ENDED, trial)
        if started is None:
            return np.empty((0, model.N_TANKS))
        first = int(started["stamp_ns"])
        last = int(ended["stamp_ns"]) if ended else float("inf")
        with self._lock:
            stamps = sorted(s for s in self.true_levels if first <= s <= last)
            return np.array([self.true_levels[s] for s in stamps]).reshape(-1, model.N_TANKS)
