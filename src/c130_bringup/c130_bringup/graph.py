"""One persistent graph for one condition: plant, fault injector, controller and
recorder, each a process started through ``ros2 run ... --ros-args --params-file``, on a
domain of its own. Trials are restarted through the reset services, never by starting
processes; a controller that dies is restarted before the next trial, and the trial it
died in is marked failed.
"""
from __future__ import annotations

import hashlib
import json
import shlex
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import yaml

from c130_fuel_sim import contract, metrics
from c130_ftc_controllers import registry

from .experiment import COMMAND_TIMEOUT, Condition, condition_identity, identity_digest
from .processes import CommandProcess, NodeProcess, wait_for
from .trial_client import RosSession, TrialClient, TrialError


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def sigterm_as_interrupt() -> None:
    """SIGTERM (a test runner's timeout, a cluster's scheduler) stops the graphs as Ctrl-C
    does, instead of ending the process with its nodes still running."""
    signal.signal(signal.SIGTERM, _raise_interrupt)


@contextmanager
def _interrupts_held():
    """Hold Ctrl-C and SIGTERM while the graph is being stopped, and raise once it is: an
    interrupt in the middle of stopping would leave processes behind."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = {sig: signal.signal(sig, lambda *_: caught.append(True))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if caught:
            raise KeyboardInterrupt


class GraphFailed(RuntimeError):
    """A node the graph cannot go on without has died."""


@dataclass
class TrialResult:
    trial: int
    fault: int
    seed: int
    steps: int
    outcome: str            # completed | failed
    reason: str
    missed_deadlines: int
    max_imbalance: float
    total_imbalance: float
    restart_ms: float = float("nan")
    """Wall ms from asking for the trial to its start event (the first measurement follows
    it at once): what moving to a new trial costs."""


def _write_params(path: Path, node_name: str, values: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({node_name: {"ros__parameters": values}}, sort_keys=True))
    return path


class Graph:
    """Use as a context manager: the processes are stopped however the block ends."""

    def __init__(self, condition: Condition, directory, domain_id: int, seed: int,
                 faults, fault_draw: str, command_timeout: float = COMMAND_TIMEOUT,
                 params_file: str | None = None, record: bool = True, bag=None):
        self.condition, self.directory = condition, Path(directory)
        self.domain_id, self.record = domain_id, record
        self.env = {"ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        params_dir, self.logs = self.directory / "params", self.directory / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        self.identity = condition_identity(condition, seed, faults, fault_draw, command_timeout)
        if params_file:  # a user's file, applied after ours (it wins): part of what ran
            self.identity["params_file_sha256"] = hashlib.sha256(
                Path(params_file).read_bytes()).hexdigest()
        self.bag = Path(bag) if bag else self.directory / "bag"
        nodes = condition.node_parameters(seed, faults, fault_draw, command_timeout)
        self.params = {
            "plant": _write_params(params_dir / "plant.yaml", "plant", nodes["plant"]),
            "fault_injector": _write_params(params_dir / "fault_injector.yaml",
                                            "fault_injector", nodes["fault_injector"]),
            "estimator": None if condition.estimator == "none" else _write_params(
                params_dir / "estimator.yaml", "estimator", nodes["estimator"]),
            "controller": None if condition.external else _write_params(
                params_dir / f"{condition.controller}.yaml", condition.controller,
                nodes[condition.controller]),
            "recorder": _write_params(params_dir / "recorder.yaml", "recorder", {
                "bag": str(self.bag), "custom_data": [f"{k}={v}" for k, v in {
                    **condition.describe(), "identity_digest": identity_digest(self.identity),
                    "identity": json.dumps(self.identity, sort_keys=True)}.items()]}),
        }
        self.user_params = params_file
        self.nodes: dict[str, NodeProcess] = {}
        self.restarts = 0
        self.died: dict[str, int] = {}  # nodes found dead when the graph was closed
        self.session: RosSession | None = None

    # --- processes ---------------------------------------------------------------------
    def _log(self, role: str) -> str:
        return str(self.logs / f"{role}{'-' + str(self.restarts) if role == 'controller' else ''}"
                   ".log")

    def _node(self, role: str, package: str, executable: str, params_file,
              leading=()) -> NodeProcess:
        args = [*leading, "--ros-args"]
        for path in (params_file, self.user_params):
            if path:
                args += ["--params-file", str(path)]
        node = NodeProcess(package, executable, args, self.env, self._log(role)).start()
        self.nodes[role] = node
        return node

    def _start_controller(self) -> None:
        """The condition's controller: a built-in by its own executable, a plugin through
        the generic one, a node of the user's by its command (in its own process group and
        the condition's domain, like ours; our parameters are not its business)."""
        condition = self.condition
        if condition.external:
            self.nodes["controller"] = CommandProcess(
                shlex.split(condition.command), self.env, self._log("controller")).start()
        elif condition.controller in registry.BUILT_IN:
            self._node("controller", "c130_ftc_controllers", condition.controller,
                       self.params["controller"])
        else:
            self._node("controller", "c130_ftc_controllers", "controller",
                       self.params["controller"], leading=[condition.controller])

    def __enter__(self) -> "Graph":
        try:
            self._bring_up()
        except BaseException:  # __exit__ is not called when __enter__ raises
            self.close()
            raise
        return self

    def _bring_up(self) -> None:
        if self.record:
            self._node("recorder", "c130_bringup", "recorder", self.params["recorder"])
        self._node("plant", "c130_fuel_sim", "plant", self.params["plant"])
        self._node("fault_injector", "c130_fuel_sim", "fault_injector",
                   self.params["fault_injector"])
        if self.params["estimator"]:
            self._node("estimator", "c130_ftc_controllers", "estimator",
                       self.params["estimator"])
        self._start_controller()
        self.session = RosSession(self.domain_id)
        self.client = self.session.add(TrialClient, node_name=f"trial_client_{self.domain_id}")
        try:
            self.client.wait_ready(timeout=30.0)
            self._wait_controller(before=(0,) * len(self._connections()))
            if self.record:
                self._wait_recorder()
            self._check_alive()
        except TrialError as err:
            self._check_alive()
            raise GraphFailed(str(err)) from None

    def _connections(self) -> tuple[int, ...]:
        """Matches ever made with the controller's publishers: by the plant's command
        reader, and by the recorder's command and decision readers (volatile readers keep
        nothing for a late match, so a trial must not start before them). Counts of
        matches ever, not of live ones: a killed controller may be dropped by DDS in the
        very moment its replacement is matched."""
        recorded = (contract.VALVE_CMD,) + (() if self.condition.external
                                             else (contract.DECISIONS,))
        return (self.client.command_matches(),
                *(self.client.recorder_matches(t) for t in recorded if self.record))

    def _wait_controller(self, before: tuple[int, ...]) -> None:
        """Until each of those has made a match since the controller started."""
        def connected():
            now = self._connections()
            return len(now) == len(before) and all(a > b for a, b in zip(now, before))
        if not wait_for(lambda: connected() or self.nodes["controller"].poll() is not None,
                        30.0):
            raise TrialError(f"the controller did not connect within 30 s (matches of its "
                             f"publishers: {self._connections()}, before it started: {before})")

    def _wait_recorder(self) -> None:
        """Until the recorder subscribes to every topic of the contract."""
        def subscribed():
            return all(any(info.node_name == "recorder"
                           for info in self.client.get_subscriptions_info_by_topic(topic))
                       for topic in contract.TOPICS)
        if not wait_for(lambda: subscribed() or self.nodes["recorder"].poll() is not None, 30.0):
            raise TrialError("the recorder did not come up")

    def dead(self) -> dict[str, int]:
        return {role: node.poll() for role, node in self.nodes.items() if node.poll() is not None}

    def _check_alive(self, roles=("plant", "fault_injector", "estimator", "recorder",
                                  "controller")) -> None:
        dead = {role: code for role, code in self.dead().items() if role in roles}
        if dead:
            role, code = next(iter(dead.items()))
            tail = self.nodes[role].output().strip().splitlines()[-1:] or [""]
            raise GraphFailed(f"{role} exited with {code}: {tail[0]}")

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop everything, the recorder last so it keeps the final events; ``died`` keeps
        the exit codes of the nodes that had died before they were asked to stop."""
        with _interrupts_held():
            self.died = self.dead()
            try:
                if self.session is not None:
                    self.session.close()
            finally:
                self.session = None
                for role in ("controller", "estimator", "fault_injector", "plant", "recorder"):
                    if role in self.nodes:
                        self.nodes[role].stop()

    # --- trials ------------------------------------------------------------------------
    def run_trial(self, timeout: float = 300.0) -> TrialResult:
        if self.nodes["controller"].poll() is not None:
            self.restarts += 1
            connected = self._connections()
            self._start_controller()
            try:
                self._wait_controller(connected)
            except TrialError as err:
                raise GraphFailed(str(err)) from None
        self._check_alive(("plant", "fault_injector", "estimator"))
        asked = time.perf_counter()
        try:
            started = self.client.start_trial()
        except TrialError as err:
            self._check_alive(("plant", "fault_injector", "estimator"))
            raise GraphFailed(str(err)) from None
        trial = int(started["trial"])
        restart_ms = (time.perf_counter() - asked) * 1e3
        deadline = time.monotonic() + timeout
        while True:
            refusal = self.client.controller_error(trial)
            if refusal is not None:  # it will answer none of this trial's steps
                self.client.forget_before(trial)
                return TrialResult(trial, int(started["fault"]), int(started["seed"]), 0,
                                   "failed", f"controller refused: {refusal}", 0,
                                   float("nan"), float("nan"), restart_ms)
            try:
                ended = self.client.wait_trial_end(trial, timeout=0.5)
                break
            except TrialError:
                self._check_alive(("plant", "estimator"))
                if time.monotonic() > deadline:
                    raise GraphFailed(f"trial {trial} did not end within {timeout} s") from None
        result = metrics.trial_metrics(self.client.trial_levels(trial))
        controller_died = self.nodes["controller"].poll() is not None
        recorder_died = self.record and self.nodes["recorder"].poll() is not None
        reason = ("controller died" if controller_died else
                  "recorder died" if recorder_died else
                  "" if ended["outcome"] == "completed" else ended["outcome"])
        self.client.forget_before(trial)
        return TrialResult(trial, int(ended["fault"]), int(ended["seed"]), int(ended["steps"]),
                           "failed" if reason else "completed", reason,
                           int(ended["missed_deadlines"]), result["max_imbalance"],
                           result["total_imbalance"], restart_ms)

