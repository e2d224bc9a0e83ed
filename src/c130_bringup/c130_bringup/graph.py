"""One persistent graph: plant, fault injector, controller and recorder (and the
estimator and the diagnoser where a condition has them), each a process started through
``ros2 run ...
--ros-args --params-file``, on a domain of its own. Trials are restarted through the reset
services, never by starting processes; a controller that dies is restarted before the
next trial, and the trial it died in is marked failed.

A graph serves one condition after another (``switch``): every node reads its parameters
again at each trial, so a new condition is new parameters set through the nodes'
parameter services, a new run of the plant (trials numbered from 0 again) and the
recorder's next bag. New processes only where a parameter cannot change in a running
node: a controller of another kind (another executable, another parameter table), another
measurement topic (a subscription), a node of the user's own, and the estimator or the
diagnoser where one condition has it and the next has not.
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

from c130_fuel_sim import contract, parameters
from c130_ftc_controllers import registry
from c130_ftc_controllers.diagnoser import DIAGNOSER
from c130_ftc_controllers.estimator import ESTIMATOR

from .experiment import COMMAND_TIMEOUT, Condition, condition_identity, identity_digest
from .processes import CommandProcess, NodeProcess, stop_together, wait_for
from .recorder_node import PARAMETERS as RECORDER_PARAMETERS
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
    fault: str
    """The scenario, canonical."""
    seed: int
    steps: int
    outcome: str            # completed | failed
    reason: str
    missed_deadlines: int
    max_imbalance: float
    total_imbalance: float
    stranded_fuel: float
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
                 params_file: str | None = None, record: bool = True, bag=None, logs=None,
                 plant_overrides: dict | None = None, live: dict | None = None):
        """``plant_overrides``: plant parameters over the condition's (``bringup --live``
        runs realtime), kept in the identity; ``live``: the live node's parameters, to
        start it with the graph (None: no live node)."""
        self.domain_id, self.record = domain_id, record
        self.plant_overrides, self.live = dict(plant_overrides or {}), live
        self.seed, self.faults, self.fault_draw = seed, list(faults), fault_draw
        self.command_timeout = command_timeout
        self.env = {"ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        self.logs = Path(logs) if logs else Path(directory) / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        self.user_params = params_file
        self.nodes: dict[str, NodeProcess] = {}
        self.starts: dict[str, int] = {}  # processes started per role, for their log names
        self.died: dict[str, int] = {}  # nodes found dead when the graph was closed
        self.session: RosSession | None = None
        self.last_end_ns = -1  # the stamp of the last trial's end event
        self._configure(condition, directory, bag)

    def _configure(self, condition: Condition, directory, bag=None) -> None:
        """The condition's identity, its nodes' parameters (written to its directory, the
        record of what ran) and its bag."""
        self.condition, self.directory = condition, Path(directory)
        self.restarts = 0
        self.identity = condition_identity(condition, self.seed, self.faults, self.fault_draw,
                                           self.command_timeout)
        if self.user_params:  # a user's file, applied after ours (it wins): part of what ran
            self.identity["params_file_sha256"] = hashlib.sha256(
                Path(self.user_params).read_bytes()).hexdigest()
        self.bag = Path(bag) if bag else self.directory / "bag"
        self.values = condition.node_parameters(self.seed, self.faults, self.fault_draw,
                                                self.command_timeout)
        if self.plant_overrides:
            self.values["plant"].update(self.plant_overrides)
            self.identity["plant_overrides"] = dict(sorted(self.plant_overrides.items()))
        if self.live is not None:
            self.values["live"] = dict(self.live)
        self.values["recorder"] = {"bag": str(self.bag), "custom_data": [
            f"{k}={v}" for k, v in {**condition.describe(),
                                    "identity_digest": identity_digest(self.identity),
                                    "identity": json.dumps(self.identity, sort_keys=True)}.items()]}
        params_dir = self.directory / "params"
        self.params = {role: _write_params(params_dir / f"{name}.yaml", name, self.values[name])
                       if name in self.values else None
                       for role, name in self._node_names(condition).items()}

    @staticmethod
    def _node_names(condition: Condition) -> dict[str, str]:
        """Each role's node name (which keys its parameters)."""
        return {"plant": "plant", "fault_injector": "fault_injector", "estimator": "estimator",
                "diagnoser": "diagnoser",
                "controller": "" if condition.external else condition.controller,
                "recorder": "recorder", "live": "live"}

    # --- processes ---------------------------------------------------------------------
    def _log(self, role: str) -> str:
        """``role.log`` for its first process, ``role-N.log`` for the N-th after it."""
        count = self.starts.get(role, 0)
        self.starts[role] = count + 1
        return str(self.logs / f"{role}{'-' + str(count) if count else ''}.log")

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

    def _start_diagnoser(self) -> None:
        """The condition's diagnoser, if it has one: ours, or a node of the user's by its
        command (like a user's controller)."""
        condition = self.condition
        if condition.diagnosis != "diagnoser":
            return
        if condition.diagnoser_command:
            self.nodes["diagnoser"] = CommandProcess(
                shlex.split(condition.diagnoser_command), self.env,
                self._log("diagnoser")).start()
        else:
            self._node("diagnoser", "c130_ftc_controllers", "diagnoser",
                       self.params["diagnoser"])

    def _wait_diagnoser(self) -> None:
        """Until the condition's diagnoser publishes on /fuel/diagnosis: the controllers
        act on no step before its word on the step before."""
        if "diagnoser" not in self.nodes:
            return

        def publishing():
            return any(info.node_name != "fault_injector" for info in
                       self.client.get_publishers_info_by_topic(contract.DIAGNOSIS))
        if not wait_for(lambda: publishing() or self.nodes["diagnoser"].poll() is not None,
                        30.0):
            raise TrialError("the diagnoser did not come up (no publisher on "
                             f"{contract.DIAGNOSIS} but the fault injector's)")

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
        if self.live is not None:
            self._node("live", "c130_bringup", "live", self.params["live"])
        self._node("plant", "c130_fuel_sim", "plant", self.params["plant"])
        self._node("fault_injector", "c130_fuel_sim", "fault_injector",
                   self.params["fault_injector"])
        if self.params["estimator"]:
            self._node("estimator", "c130_ftc_controllers", "estimator",
                       self.params["estimator"])
        self._start_diagnoser()
        self._start_controller()
        self.session = RosSession(self.domain_id)
        self.client = self.session.add(TrialClient, node_name=f"trial_client_{self.domain_id}",
                                       collect_levels=False)  # the end events' metrics
        try:
            self.client.wait_ready(timeout=30.0)
            self._wait_controller(before=(0,) * len(self._connections()))
            self._wait_diagnoser()
            if self.record:
                self._wait_recorder()
            if self.live is not None:
                self._wait_live()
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
        """Until each of those has made a match since the controller started, and (ours,
        which say so) its writers have matched the plant's and the recorder's readers: the
        readers are volatile, and a reader's match can come before the writer's, whose
        first command would then be lost (the plant waited out its timeout at step 0)."""
        expected = (1 + self.record, int(self.record))  # command, decision readers

        def writers_matched() -> bool:
            if self.condition.external:  # a user's node does not say
                return True
            found = self.client.controller_readers(self.nodes["controller"].proc.pid)
            return all(n >= want for n, want in zip(found, expected))

        def connected():
            now = self._connections()
            return (len(now) == len(before) and all(a > b for a, b in zip(now, before))
                    and writers_matched())
        if not wait_for(lambda: connected() or self.nodes["controller"].poll() is not None,
                        30.0):
            readers = ("" if self.condition.external else ", readers its writers matched: "
                       f"{self.client.controller_readers(self.nodes['controller'].proc.pid)}"
                       f" of {expected}")
            raise TrialError(f"the controller did not connect within 30 s (matches of its "
                             f"publishers: {self._connections()}, before it started: {before}"
                             f"{readers})")

    def _wait_recorder(self) -> None:
        """Until the recorder subscribes to every topic of the contract."""
        def subscribed():
            return all(any(info.node_name == "recorder"
                           for info in self.client.get_subscriptions_info_by_topic(topic))
                       for topic in contract.TOPICS)
        if not wait_for(lambda: subscribed() or self.nodes["recorder"].poll() is not None, 30.0):
            raise TrialError("the recorder did not come up")

    def _wait_live(self) -> None:
        """Until the live node reads the trial events (it knows the trial from its start)."""
        def reading():
            return any(info.node_name == "live" for info in
                       self.client.get_subscriptions_info_by_topic(contract.TRIAL_EVENTS))
        if not wait_for(lambda: reading() or self.nodes["live"].poll() is not None, 30.0):
            raise TrialError("the live node did not come up")
        if self.nodes["live"].poll() is not None:
            tail = self.nodes["live"].output().strip().splitlines()[-1:] or [""]
            raise TrialError(f"the live node exited with {self.nodes['live'].poll()}: {tail[0]}")

    def dead(self) -> dict[str, int]:
        return {role: node.poll() for role, node in self.nodes.items() if node.poll() is not None}

    def _check_alive(self, roles=("plant", "fault_injector", "estimator", "diagnoser",
                                  "recorder", "controller")) -> None:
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
                stop_together([self.nodes[role] for role in
                               ("controller", "estimator", "diagnoser", "fault_injector",
                                "plant", "live") if role in self.nodes])
                if "recorder" in self.nodes:
                    self.nodes["recorder"].stop()

    # --- the next condition ------------------------------------------------------------
    def switch(self, condition: Condition, directory) -> None:
        """Serve ``condition`` next, into ``directory``: parameters set where the nodes can
        take them, processes started only where they cannot (the module says which). The
        recorder first gets everything of the last trial, then opens the next bag, so no
        message lands in another condition's bag; GraphFailed if a node refuses."""
        if self.user_params:
            raise ValueError("a graph started with a user's params file serves one condition")
        previous, client = self.condition, self.client
        try:
            if self.record and not wait_for(
                    lambda: client.recorder_flushed_ns() >= self.last_end_ns, 10.0):
                raise TrialError("the recorder did not finish the last trial's record")
            self._configure(condition, directory)
            tables = self._tables(condition)
            if self.record:
                client.set_parameters("recorder", self.values["recorder"], RECORDER_PARAMETERS)
            client.set_parameters("plant", self.values["plant"], tables["plant"])
            client.new_run(self.condition.name)
            announced = client.announced_scenario
            client.set_parameters("fault_injector", self.values["fault_injector"],
                                  tables["fault_injector"])  # it announces the first scenario
            if not wait_for(lambda: client.announced_scenario > announced, 10.0):
                raise TrialError("the fault injector announced no scenario for the new run")
            # New processes only now: the newest diagnosis they find is the new run's, so
            # they act on none of the earlier trials the plant's history still holds.
            self._switch_estimator(previous)
            self._switch_diagnoser(previous)
            self._switch_controller(previous)
            self._check_alive()
        except TrialError as err:
            self._check_alive()
            raise GraphFailed(str(err)) from None

    def _tables(self, condition: Condition) -> dict:
        """Every node's parameter table, the values resolved over it (so a parameter the
        previous condition set and this one leaves at its default is set back to it)."""
        tables = {"plant": parameters.PLANT, "fault_injector": parameters.FAULT_INJECTOR,
                  "estimator": ESTIMATOR, "diagnoser": DIAGNOSER}
        if not condition.external:
            tables[condition.controller] = registry.parameters(condition.controller)
        for name, table in tables.items():
            if name in self.values:
                self.values[name] = parameters.resolve(table, self.values[name])
        return tables

    @staticmethod
    def same_processes(a: Condition, b: Condition) -> bool:
        """Whether a graph serving ``a`` serves ``b`` with the processes it has."""
        topic = "measurement_topic"
        return (not a.external and not b.external and a.controller == b.controller
                and a.controller_params().get(topic) == b.controller_params().get(topic)
                and (a.estimator == "none") == (b.estimator == "none"))

    def _switch_estimator(self, previous: Condition) -> None:
        if previous.estimator != "none" and self.condition.estimator != "none":
            self.client.set_parameters("estimator", self.values["estimator"], ESTIMATOR)
            return
        if "estimator" in self.nodes:
            self.nodes.pop("estimator").stop()
        if self.params["estimator"]:
            self._node("estimator", "c130_ftc_controllers", "estimator",
                       self.params["estimator"])
            self.client.parameter_service("estimator")  # it is up

    def _switch_diagnoser(self, previous: Condition) -> None:
        ours = {c.diagnosis == "diagnoser" and not c.diagnoser_command
                for c in (previous, self.condition)}
        if ours == {True}:
            self.client.set_parameters("diagnoser", self.values["diagnoser"], DIAGNOSER)
            return
        if "diagnoser" in self.nodes:
            self.nodes.pop("diagnoser").stop()
        self._start_diagnoser()
        self._wait_diagnoser()

    def _switch_controller(self, previous: Condition) -> None:
        condition = self.condition
        if self.same_processes(previous, condition) and self.nodes["controller"].poll() is None:
            # its kind, executable and subscriptions: only its parameters differ
            self.client.set_parameters(condition.controller, self.values[condition.controller],
                                       registry.parameters(condition.controller))
            return
        connected = self._connections()  # matches ever, of the topics this condition has
        previous_controller = self.nodes.pop("controller")
        previous_controller.interrupt()  # it stops while the next one starts
        self._start_controller()
        try:
            self._wait_controller(connected)
        finally:  # gone before any trial: no two controllers answer one
            previous_controller.stop()
        if not condition.external:  # discovered now, so the next condition's switch is quick
            self.client.parameter_service(condition.controller)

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
        self._check_alive(("plant", "fault_injector", "estimator", "diagnoser"))
        asked = time.perf_counter()
        try:
            started = self.client.start_trial()
        except TrialError as err:
            self._check_alive(("plant", "fault_injector", "estimator", "diagnoser"))
            raise GraphFailed(str(err)) from None
        trial = int(started["trial"])
        restart_ms = (time.perf_counter() - asked) * 1e3
        deadline = time.monotonic() + timeout
        while True:
            refusal = self.client.controller_error(started.get("run", ""), trial)
            if refusal is not None:  # it will answer none of this trial's steps
                self.client.forget_before(trial)
                return TrialResult(trial, str(contract.scenario_of(started)),
                                   int(started["seed"]), 0, "failed",
                                   f"controller refused: {refusal}", 0, float("nan"),
                                   float("nan"), float("nan"), restart_ms)
            try:
                ended = self.client.wait_trial_end(trial, timeout=0.5)
                break
            except TrialError:
                self._check_alive(("plant", "estimator", "diagnoser"))
                if time.monotonic() > deadline:
                    raise GraphFailed(f"trial {trial} did not end within {timeout} s") from None
        controller_died = self.nodes["controller"].poll() is not None
        recorder_died = self.record and self.nodes["recorder"].poll() is not None
        reason = ("controller died" if controller_died else
                  "recorder died" if recorder_died else
                  "" if ended["outcome"] == "completed" else ended["outcome"])
        self.client.forget_before(trial)
        self.last_end_ns = int(ended["stamp_ns"])
        return TrialResult(trial, str(contract.scenario_of(ended)), int(ended["seed"]),
                           int(ended["steps"]), "failed" if reason else "completed", reason,
                           int(ended["missed_deadlines"]),
                           *(float(ended.get(name, "nan")) for name in contract.END_METRICS),
                           restart_ms)

