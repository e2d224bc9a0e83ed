"""One persistent graph: plant, fault injector, controller and recorder (and the
estimator and the diagnoser where a condition has them), each a process started through
``ros2 run ... --ros-args --params-file``, on a domain of its own. Trials are restarted
through the reset services, never by starting processes.

The graph heals: a node that dies is started again (``_restart``, one way for every
role: its parameters, plus what a replacement continues from: the plant's next trial,
seed and clock, the fault injector's draws and scenario ids, the recorder's bag in its
next file, after the stamps its predecessor wrote), and the trial in flight when it died
runs again under its own number, seeds and scenario, so in lockstep with the same result.
A role that dies ``MAX_DEATHS`` times in one condition fails it, with its log's last
lines. The plant is told whose valve commands count (``command_author``): the
controller it started, by its node name, or the node a user's ``command:`` added.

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
from collections import Counter
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import yaml

from c130_bringup.bags.recorder_node import PARAMETERS as RECORDER_PARAMETERS
from c130_bringup.experiment.config import (
    COMMAND_TIMEOUT,
    Condition,
    condition_identity,
    identity_digest,
)
from c130_bringup.graph.processes import (
    CommandProcess,
    NodeProcess,
    param_text,
    stop_together,
    wait_for,
)
from c130_bringup.graph.trial_client import LatestStamp, RosSession, TrialClient, TrialError
from c130_fuel_sim import contract, parameters
from c130_fuel_sim.writers import full_name, writers_of
from c130_ftc_controllers import registry
from c130_ftc_controllers.diagnoser import DIAGNOSER
from c130_ftc_controllers.estimator import ESTIMATOR

#: How often one role may die in one condition: the last death fails the condition (a node
#: that dies again and again is broken, and restarting it would loop).
MAX_DEATHS = 3
#: Steps a replacement plant leaves after the last stamp the graph saw (a step may have
#: gone out to the controller before the plant's /clock of it did).
CLOCK_MARGIN_STEPS = 10
#: Roles in the order a graph starts them: the recorder first, so it misses nothing.
ROLES = ("recorder", "plant", "fault_injector", "estimator", "diagnoser", "controller")
#: Each role's package and executable (a controller's depends on the condition).
EXECUTABLES = {"recorder": ("c130_bringup", "recorder"), "plant": ("c130_fuel_sim", "plant"),
               "fault_injector": ("c130_fuel_sim", "fault_injector"),
               "estimator": ("c130_ftc_controllers", "estimator"),
               "diagnoser": ("c130_ftc_controllers", "diagnoser"),
               "live": ("c130_bringup", "live")}
#: Each role's own writer, by which a process of it is known to be up.
OUTPUTS = {"recorder": contract.DIAGNOSTICS, "plant": contract.LEVELS,
           "fault_injector": contract.LEAK, "estimator": contract.ESTIMATED_LEVELS,
           "diagnoser": contract.DIAGNOSIS, "controller": contract.VALVE_CMD}
#: The matches on the command path (a reader's, as the plant and the recorder count them,
#: and our controller's writers') that a new process of each role must make before a
#: trial: the readers are volatile, so a command sent before its writer and reader have
#: both matched is lost.
LINKS = {"plant": ("plant.command", "controller.command"),
         "recorder": ("recorder.command", "recorder.decisions", "controller.command",
                      "controller.decisions"),
         "controller": ("plant.command", "recorder.command", "recorder.decisions",
                        "controller.command", "controller.decisions")}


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


class _NodeDied(Exception):
    """A node died while a trial was under way (or as it ended): the trial runs again."""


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
    attempts: int = 1
    """How often the trial was started: more than once when a node died while it ran."""


def _write_params(path: Path, node_name: str, values: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({node_name: {"ros__parameters": values}}, sort_keys=True))
    return path


class Graph:
    """Use as a context manager: the processes are stopped however the block ends."""

    def __init__(self, condition: Condition, directory, domain_id: int, seed: int,
                 faults, fault_draw: str, command_timeout: float = COMMAND_TIMEOUT,
                 params_file: str | None = None, record: bool = True, bag=None, logs=None,
                 plant_params: dict | None = None, live: dict | None = None):
        """``plant_params`` override the condition's plant parameters (the realtime mode
        and rate of ``bringup --live`` and of the soak), kept in the identity; ``live``:
        the live node's parameters, to start it with the graph (None: no live node; an
        observer, not healed: the graph goes on without it)."""
        self.domain_id, self.record, self.live = domain_id, record, live
        self.seed, self.faults, self.fault_draw = seed, list(faults), fault_draw
        self.command_timeout = command_timeout
        self.plant_params = dict(plant_params or {})
        self.env = {"ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        self.logs = Path(logs) if logs else Path(directory) / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        self.user_params = params_file
        self.nodes: dict[str, NodeProcess | CommandProcess] = {}
        self.starts: dict[str, int] = {}  # processes started per role, for their log names
        self.died: dict[str, int] = {}  # nodes found dead when the graph was closed
        self.session: RosSession | None = None
        self.last_end_ns = -1  # the stamp of the last trial's end event
        self.author = ""  # the node whose commands the plant takes
        self._configure(condition, directory, bag)

    def _configure(self, condition: Condition, directory, bag=None) -> None:
        """The condition's identity, its nodes' parameters (written to its directory, the
        record of what ran) and its bag."""
        self.condition, self.directory = condition, Path(directory)
        self.restarts: Counter[str] = Counter()  # processes started again, by role
        self.reruns: list[dict] = []  # trials run again, and why
        self.next_trial = 0  # the next trial to run
        self.returned = 0  # trials run_trial has returned
        self.attempts: Counter[int] = Counter()  # starts, by trial
        self.ends: dict[int, int] = {}  # the end stamp of each trial run
        self.why = ""  # what died last
        self._nodes_next: int | None = 0  # the trial the plant and injector serve next
        self.identity = condition_identity(condition, self.seed, self.faults, self.fault_draw,
                                           self.command_timeout)
        if self.user_params:  # a user's file, applied after ours (it wins): part of what ran
            self.identity["params_file_sha256"] = hashlib.sha256(
                Path(self.user_params).read_bytes()).hexdigest()
        if self.plant_params:
            self.identity["nodes"]["plant"].update(self.plant_params)
        self.bag = Path(bag) if bag else self.directory / "bag"
        self.values = condition.node_parameters(self.seed, self.faults, self.fault_draw,
                                                self.command_timeout)
        self.values["plant"].update(self.plant_params)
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

    def _roles(self) -> list[str]:
        """The roles of the current condition's graph, in start order."""
        condition = self.condition
        present = {"recorder": self.record, "estimator": bool(self.params["estimator"]),
                   "diagnoser": condition.diagnosis == "diagnoser"}
        return [role for role in ROLES if present.get(role, True)]

    # --- processes ---------------------------------------------------------------------
    def _log(self, role: str) -> str:
        """``role.log`` for its first process, ``role-N.log`` for the N-th after it."""
        count = self.starts.get(role, 0)
        self.starts[role] = count + 1
        return str(self.logs / f"{role}{'-' + str(count) if count else ''}.log")

    def _launch(self, role: str, resume: dict | None = None) -> None:
        """Start ``role``'s process for the current condition: ours through ``ros2 run``
        with its params file (the user's after it) and ``resume`` (what a replacement
        continues from) after both; a node of the user's by its command, in its own
        process group on the condition's domain (our parameters are not its business)."""
        condition = self.condition
        command = {"controller": condition.command,
                   "diagnoser": condition.diagnoser_command}.get(role, "")
        if command:
            self.nodes[role] = CommandProcess(shlex.split(command), self.env,
                                              self._log(role)).start()
            return
        leading = []
        if role != "controller":
            package, executable = EXECUTABLES[role]
        elif condition.controller in registry.BUILT_IN:
            package, executable = "c130_ftc_controllers", condition.controller
        else:  # a plugin, through the generic executable
            package, executable, leading = "c130_ftc_controllers", "controller", \
                [condition.controller]
        args = [*leading, "--ros-args"]
        for path in (self.params[role], self.user_params):
            if path:
                args += ["--params-file", str(path)]
        for name, value in (resume or {}).items():
            args += ["-p", f"{name}:={param_text(value)}"]
        self.nodes[role] = NodeProcess(package, executable, args, self.env,
                                       self._log(role)).start()

    def __enter__(self) -> "Graph":
        try:
            self._bring_up()
        except BaseException:  # __exit__ is not called when __enter__ raises
            self.close()
            raise
        return self

    def _bring_up(self) -> None:
        if self.live is not None:  # first: it reads what the others publish from the start
            self._launch("live")
        for role in self._roles():
            self._launch(role)
        self.session = RosSession(self.domain_id)
        self.client = self.session.add(TrialClient, node_name=f"trial_client_{self.domain_id}",
                                       collect_levels=False)  # the end events' metrics
        self.clock = self.session.add(LatestStamp, spin=False,
                                      node_name=f"graph_clock_{self.domain_id}")
        try:
            self.client.wait_ready(timeout=30.0)
            self._wait_links("controller", {})
            if "diagnoser" in self.nodes:
                self._wait_up("diagnoser", set())
            if self.record:
                self._wait_recorder()
            if self.live is not None:
                self._wait_live()
            self._name_author(set())
            self._check_alive()
        except TrialError as err:
            self._check_alive()
            raise GraphFailed(str(err)) from None

    def _links(self) -> dict[str, int]:
        """Matches ever made on the command path, each as the process of its role now
        running last said (0 before it has said anything): by the plant's command reader,
        the recorder's command and decision readers, and our controller's command and
        decision writers. Counts of matches ever, not of live ones: a killed node may be
        dropped by DDS in the very moment its replacement is matched."""
        client, pid = self.client, self._pid
        links = {"plant.command": client.command_matches(pid("plant"))}
        if self.record:
            links["recorder.command"] = client.recorder_matches(contract.VALVE_CMD,
                                                                pid("recorder"))
        if not self.condition.external:
            if self.record:
                links["recorder.decisions"] = client.recorder_matches(contract.DECISIONS,
                                                                      pid("recorder"))
            links["controller.command"], links["controller.decisions"] = \
                client.controller_matches(pid("controller"))
        return links

    def _pid(self, role: str) -> int:
        return self.nodes[role].proc.pid

    def _wait_links(self, role: str, before: dict[str, int]) -> None:
        """Until the command path's matches touching ``role``'s new process are made: each
        of its own counters above 0 (our new controller's writers: one match per reader of
        its topic), and each partner's above what it was ``before`` the process started.
        A reader's match can come before the writer's, whose first command would then be
        lost (the plant waited out its timeout at step 0), so both sides are waited for;
        a controller of the user's says nothing, and only the readers' side counts."""
        readers = {"controller.command": 1 + self.record, "controller.decisions": self.record}

        def wanted(link: str) -> int:
            if link.startswith(role + "."):
                return readers.get(link, 1)
            return before.get(link, 0) + 1

        def linked() -> bool:
            now = self._links()
            return all(now[link] >= wanted(link) for link in LINKS.get(role, ()) if link in now)
        if not wait_for(lambda: linked() or self.nodes[role].poll() is not None, 30.0):
            raise TrialError(f"the {role} did not connect within 30 s (matches on the "
                             f"command path: {self._links()}, before it started: {before})")

    def _wait_up(self, role: str, before: set[bytes]) -> None:
        """Until the new process of ``role`` writes its output (a writer the graph did not
        list ``before`` it started): the controllers act on no step before a diagnoser's
        word on the step before, and a replacement must be there when its trial starts."""
        name = self._node_names(self.condition).get(role, "")

        def up():
            return any(gid not in before and (role in ("controller", "diagnoser")
                                              or node == full_name(name))
                       for gid, node in writers_of(self.client, OUTPUTS[role]).items())
        if not wait_for(lambda: up() or self.nodes[role].poll() is not None, 30.0):
            raise TrialError(f"the {role} did not come up (no new writer on "
                             f"{OUTPUTS[role]} within 30 s)")

    def _wait_recorder(self) -> None:
        """Until the recorder's process subscribes to every topic of the contract."""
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

    def _name_author(self, before: set[bytes]) -> None:
        """Tell the plant whose commands count: our controller, by its node's name; a
        node of the user's by the node of the command writer that appeared when it
        started (the writers the graph listed ``before`` it started excepted)."""
        if not self.condition.external:
            author = full_name(self.condition.controller)
        else:
            def new_writers() -> set[str]:
                return {node for gid, node in writers_of(self.client, contract.VALVE_CMD)
                        .items() if gid not in before}
            if not wait_for(lambda: new_writers() or self.nodes["controller"].poll()
                            is not None, 30.0):
                raise TrialError(f"the command {self.condition.command!r} added no writer "
                                 f"on {contract.VALVE_CMD}")
            found = new_writers()
            if len(found) > 1:
                raise TrialError(f"more than one new writer on {contract.VALVE_CMD} "
                                 f"({', '.join(sorted(found))}): cannot tell which is the "
                                 f"command {self.condition.command!r}'s")
            author = found.pop() if found else self.author
        self.author = author
        self.client.set_parameters("plant", {"command_author": author}, parameters.PLANT)

    def dead(self) -> dict[str, int]:
        return {role: node.poll() for role, node in self.nodes.items() if node.poll() is not None}

    def _check_alive(self, roles=ROLES) -> None:
        dead = {role: code for role, code in self.dead().items() if role in roles}
        if dead:
            role, code = next(iter(dead.items()))
            raise GraphFailed(f"{role} exited with {code}: {self._tail(role, 1)}")

    def _tail(self, role: str, lines: int = 5) -> str:
        """The last lines of the log of ``role``'s process."""
        return " | ".join(self.nodes[role].output().strip().splitlines()[-lines:])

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

    # --- healing -----------------------------------------------------------------------
    def heal(self) -> list[str]:
        """Start again every node of the graph found dead, in start order; what died, as
        'plant exited with -9'. GraphFailed when a role has died ``MAX_DEATHS`` times in
        this condition, or its replacement does not come up."""
        died = []
        for role in ROLES:
            node = self.nodes.get(role)
            if node is None or node.poll() is None:
                continue
            code = node.stop()  # reaped, and what its middleware left in /dev/shm removed
            deaths = self.restarts[role] + 1
            if deaths >= MAX_DEATHS:
                raise GraphFailed(f"{role} died {deaths} times in this condition (exit "
                                  f"{code}); its log ends: {self._tail(role)}")
            died.append(f"{role} exited with {code}")
            self.restarts[role] = deaths
            if role == "recorder":  # what it had not written whole is not in the bag
                flushed = self.client.recorder_flushed_ns(node.proc.pid)
                lost = [trial for trial, end_ns in self.ends.items() if end_ns > flushed]
                self.next_trial = min([self.next_trial, *lost])
            try:
                self._restart(role)
            except TrialError as err:
                self._check_alive()
                raise GraphFailed(str(err)) from None
        if died:
            self.why, self._nodes_next = "; ".join(died), None
        return died

    def _restart(self, role: str) -> None:
        """``role`` in a new process, told what it continues from, once it is up and, on the
        command path, linked (a new controller: the plant told its author again)."""
        before = self._links()
        writers = set(writers_of(self.client, OUTPUTS[role]))
        self._launch(role, self._resume(role))
        self._wait_up(role, writers)
        if role in LINKS:
            self._wait_links(role, {k: v for k, v in before.items()
                                    if not k.startswith(role + ".")})
        if role == "controller":
            self._name_author(writers)
            if not self.condition.external:
                self.client.parameter_service(self.condition.controller)

    def _resume(self, role: str) -> dict:
        """What a replacement of ``role`` continues from: where the trials are (the next
        to run is ``next_trial``) and the last stamp the graph has seen published (what
        a recorder, estimator or diagnoser replacement gets again from the writers'
        histories belongs to trials that are done, or that run again)."""
        latest = max(self.clock.read(), self.client.latest_event_ns())
        if role == "plant":
            dt_ns = round(self.values["plant"].get("dt", 1.0) * 1e9)
            return {"next_trial": self.next_trial, "seed": self._plant_seed(self.next_trial),
                    "clock_after_ns": max(latest, 0) + CLOCK_MARGIN_STEPS * dt_ns,
                    **({"command_author": self.author} if self.author else {})}
        if role == "fault_injector":
            return {"first_draw": self.next_trial,
                    "first_scenario_id": self.client.announced_scenario + 1}
        if role == "recorder":
            return {"continue_bag": True, "after_ns": latest}
        if role in ("estimator", "diagnoser") and role in self.values:
            return {"after_ns": latest}
        return {}  # a controller follows the trials from the plant's history

    def _plant_seed(self, trial: int) -> int:
        """Trial ``trial``'s plant seed: the campaign seed plus its number."""
        return int(self.values["plant"]["seed"]) + trial

    def _rewind(self, trial: int) -> None:
        """Trial ``trial`` again from the nodes that live on: the plant's seed and number,
        and the fault injector's draw (announced at once, with a new scenario id)."""
        client = self.client
        client.set_parameters("plant", {"seed": self._plant_seed(trial), "next_trial": trial},
                              parameters.PLANT)
        announced = client.announced_scenario
        client.set_parameters("fault_injector", {"first_draw": trial},
                              parameters.FAULT_INJECTOR)
        if not wait_for(lambda: client.announced_scenario > announced, 10.0):
            raise TrialError(f"the fault injector did not announce trial {trial}'s scenario")

    # --- the next condition ------------------------------------------------------------
    def switch(self, condition: Condition, directory) -> None:
        """Serve ``condition`` next, into ``directory``: parameters set where the nodes can
        take them, processes started only where they cannot (the module says which). The
        recorder first gets everything of the last trial, then opens the next bag, so no
        message lands in another condition's bag; GraphFailed if a node refuses."""
        if self.user_params:
            raise ValueError("a graph started with a user's params file serves one condition")
        self.settle()  # the last condition's trials whole in its bag, every node alive
        previous, client = self.condition, self.client
        try:
            self._configure(condition, directory)
            tables = self._tables(condition)
            if self.record:
                client.set_parameters("recorder", self.values["recorder"], RECORDER_PARAMETERS)
            client.set_parameters("plant", {**self.values["plant"],
                                            "command_author": self.author}, tables["plant"])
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
            self._launch("estimator")
            self.client.parameter_service("estimator")  # it is up

    def _switch_diagnoser(self, previous: Condition) -> None:
        ours = {c.diagnosis == "diagnoser" and not c.diagnoser_command
                for c in (previous, self.condition)}
        if ours == {True}:
            self.client.set_parameters("diagnoser", self.values["diagnoser"], DIAGNOSER)
            return
        writers = set(writers_of(self.client, contract.DIAGNOSIS))
        if "diagnoser" in self.nodes:
            self.nodes.pop("diagnoser").stop()
        if self.condition.diagnosis == "diagnoser":
            self._launch("diagnoser")
            self._wait_up("diagnoser", writers)

    def _switch_controller(self, previous: Condition) -> None:
        condition = self.condition
        if self.same_processes(previous, condition) and self.nodes["controller"].poll() is None:
            # its kind, executable and subscriptions: only its parameters differ
            self.client.set_parameters(condition.controller, self.values[condition.controller],
                                       registry.parameters(condition.controller))
            return
        before = self._links()  # matches ever, of the topics this condition has
        writers = set(writers_of(self.client, contract.VALVE_CMD))
        previous_controller = self.nodes.pop("controller")
        previous_controller.interrupt()  # it stops while the next one starts
        self._launch("controller")
        try:
            self._wait_links("controller", before)
        finally:  # gone before any trial: no two controllers answer one
            previous_controller.stop()
        self._name_author(writers)
        if not condition.external:  # discovered now, so the next condition's switch is quick
            self.client.parameter_service(condition.controller)

    # --- trials ------------------------------------------------------------------------
    def run_trial(self, timeout: float = 300.0) -> TrialResult:
        """The condition's next trial. A node that dies while it runs is started again and
        the trial runs again, under its own number, seeds and scenario (``reruns`` says
        which and why); so do the trials a dead recorder had not written whole."""
        result = self._run_through(self.returned, timeout)
        self.returned += 1
        return result

    def settle(self, timeout: float = 300.0) -> None:
        """Until the recorder has written whole every trial the condition has run (those it
        lost with its death run again): after a condition's last trial, before its bag is
        closed or the graph serves another."""
        while True:
            self._run_through(self.returned - 1, timeout)
            if not self.record:
                return
            recorder = self.nodes["recorder"]

            def flushed(recorder=recorder) -> bool:
                return self.client.recorder_flushed_ns(recorder.proc.pid) >= self.last_end_ns
            if not wait_for(lambda recorder=recorder: recorder.poll() is not None
                            or flushed(), 10.0):
                raise GraphFailed("the recorder did not finish the last trial's record")
            if recorder.poll() is None:
                return

    def _run_through(self, target: int, timeout: float) -> TrialResult | None:
        """Every trial from ``next_trial`` on through ``target``, healing the graph first
        and whenever a node dies (a trial it cut short runs again); ``target``'s result.
        Trials before ``target`` run here only because the recorder lost them: their
        results were returned before (and are the same)."""
        result = None
        self.heal()
        while self.next_trial <= target:
            trial = self.next_trial
            try:
                if self._nodes_next != trial:
                    self._rewind(trial)
                if self.attempts[trial]:
                    self.reruns.append({"trial": trial, "attempt": self.attempts[trial] + 1,
                                        "why": self.why})
                self.attempts[trial] += 1
                result = self._attempt(trial, timeout)
            except (_NodeDied, TrialError) as err:
                if isinstance(err, TrialError) and not self.dead():
                    raise GraphFailed(str(err)) from None
                self.heal()
                continue
            result.attempts = self.attempts[trial]
            self.next_trial = trial + 1
        return result

    def _attempt(self, number: int, timeout: float) -> TrialResult:
        """One attempt at trial ``number``; _NodeDied if a node dies before it has ended."""
        if self.dead():
            raise _NodeDied
        self._nodes_next = None  # until the plant has numbered it
        asked = time.perf_counter()
        try:
            started = self.client.start_trial()
        except TrialError:
            if self.dead():
                raise _NodeDied from None
            raise
        trial = int(started["trial"])
        self._nodes_next = trial + 1
        if trial != number:
            raise GraphFailed(f"the plant started trial {trial}, not trial {number}")
        restart_ms = (time.perf_counter() - asked) * 1e3
        deadline = time.monotonic() + timeout
        while True:
            refusal = self.client.controller_error(started.get("run", ""), trial)
            if refusal is not None:  # it will answer none of this trial's steps
                self.client.forget_before(trial)
                self.ends[trial] = int(started["stamp_ns"])
                return TrialResult(trial, str(contract.scenario_of(started)),
                                   int(started["seed"]), 0, "failed",
                                   f"controller refused: {refusal}", 0, float("nan"),
                                   float("nan"), float("nan"), restart_ms)
            try:
                ended = self.client.wait_trial_end(trial, timeout=0.2)
                break
            except TrialError:
                if self.dead():
                    raise _NodeDied from None
                if time.monotonic() > deadline:
                    raise GraphFailed(f"trial {trial} did not end within {timeout} s") from None
        if self.dead():  # it may have died as the trial ended: what it did is not sure
            raise _NodeDied
        reason = "" if ended["outcome"] == "completed" else ended["outcome"]
        if ended.get("contested"):
            reason = f"contested: {ended['contested']}"
        self.client.forget_before(trial)
        self.last_end_ns = self.ends[trial] = int(ended["stamp_ns"])
        return TrialResult(trial, str(contract.scenario_of(ended)), int(ended["seed"]),
                           int(ended["steps"]), "failed" if reason else "completed", reason,
                           int(ended["missed_deadlines"]),
                           *(float(ended.get(name, "nan")) for name in contract.END_METRICS),
                           restart_ms)
