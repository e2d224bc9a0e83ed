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
import os
import signal
import time
from collections import Counter
from pathlib import Path

from c130_bringup.bags.writer import RECORDER as RECORDER_PARAMETERS, BagWriter
from c130_bringup.experiment.conditions import COMMAND_TIMEOUT, Condition
from c130_bringup.experiment.identity import bag_custom_data, condition_identity
from c130_bringup.experiment.records import TrialResult
from c130_bringup.graph.launcher import Launcher
from c130_bringup.graph.processes import (
    interrupts_held,
    stop_together,
    wait_for,
)
from c130_bringup.graph.readiness import Readiness
from c130_bringup.graph.roles import (
    CLOCK_MARGIN_STEPS,
    LINKS,
    MAX_DEATHS,
    OUTPUTS,
    ROLES,
    GraphFailed,
    node_names,
    write_params,
)
from c130_bringup.graph.trial_client import LatestStamp, RosSession, TrialClient, TrialError
from c130_fuel_sim import parameters, protocol
from c130_fuel_sim.writers import writers_of
from c130_ftc_controllers import registry
from c130_ftc_controllers.diagnoser import DIAGNOSER
from c130_ftc_controllers.estimator import ESTIMATOR
from c130_ftc_controllers.prognoser import PROGNOSER

#: Wall seconds a live recorder may take to write the last trial whole before the graph
#: takes it for stalled, kills it and starts another (which the lost trials run again for).
RECORDER_STALL_S = 10.0
#: Wall seconds the next trial waits for a follower's word on the last measurement (see
#: ``_wait_followers``): for a user's node (one that says nothing of it costs this wait, no
#: more), and for ours, which always says it: a prognoser started with its condition loads
#: its kernels on its first prognosis, which took over 10 s on a loaded two-core machine (a
#: trial's prognoses all went missing from its bag in silence).
FOLLOWER_WAIT = {"user": 10.0, "ours": 120.0}


class _NodeDied(Exception):
    """A node died while a trial was under way (or as it ended): the trial runs again."""


class Graph:
    """Use as a context manager: the processes are stopped however the block ends."""

    def __init__(self, condition: Condition, directory, domain_id: int, seed: int,
                 faults, fault_draw: str, command_timeout: float = COMMAND_TIMEOUT,
                 params_file: str | None = None, record: bool = True, bag=None, logs=None,
                 live: dict | None = None):
        """``live``: the live node's parameters, to start it with the graph (None: no live node; an
        observer, not healed: the graph goes on without it)."""
        self.domain_id, self.record, self.live = domain_id, record, live
        self.seed, self.faults, self.fault_draw = seed, list(faults), fault_draw
        self.command_timeout = command_timeout
        self.env = {"ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        self.logs = Path(logs) if logs else Path(directory) / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        self.user_params = params_file
        self.launcher = Launcher(self.env, self.logs, params_file)
        self.nodes = self.launcher.nodes  # each role's process
        self.died: dict[str, int] = {}  # nodes found dead when the graph was closed
        self.stalled: dict[str, str] = {}  # nodes killed alive for doing nothing, and why
        self.session: RosSession | None = None
        self.last_end_ns = -1  # the stamp of the last trial's end event
        self.author = ""  # the node whose commands the plant takes
        self.up = False  # brought up: every node up and linked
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
        self.bag = Path(bag) if bag else self.directory / "bag"
        self.values = condition.node_parameters(self.seed, self.faults, self.fault_draw,
                                                self.command_timeout)
        if self.live is not None:
            self.values["live"] = dict(self.live)
        self.values["recorder"] = {"bag": str(self.bag), "custom_data": [
            f"{k}={v}" for k, v in bag_custom_data(condition, self.identity).items()]}
        params_dir = self.directory / "params"
        self.params = {role: write_params(params_dir / f"{name}.yaml", name, self.values[name])
                       if name in self.values else None
                       for role, name in node_names(condition).items()}

    def _roles(self) -> list[str]:
        """The roles of the current condition's graph, in start order."""
        condition = self.condition
        present = {"recorder": self.record, "estimator": bool(self.params["estimator"]),
                   "diagnoser": condition.diagnosis.by_diagnoser,
                   "prognoser": condition.prognoser != "none"}
        return [role for role in ROLES if present.get(role, True)]

    def __enter__(self) -> Graph:
        try:
            self._bring_up()
        except BaseException:  # __exit__ is not called when __enter__ raises
            self.close()
            raise
        return self

    def _bring_up(self) -> None:
        """Every role's process, then a wait until each is up and linked; a node that dies
        meanwhile is started again as ``heal`` does mid-run (``MAX_DEATHS`` bounds it, and
        the failure then names the node and ends with its log)."""
        if self.live is not None:  # first: it reads what the others publish from the start
            self._launch("live")
        for role in self._roles():
            self._launch(role)
        self.session = RosSession(self.domain_id)
        self.client = self.session.add(TrialClient, node_name=f"trial_client_{self.domain_id}",
                                       collect_levels=False)  # the end events' metrics
        self.clock = self.session.add(LatestStamp, spin=False,
                                      node_name=f"graph_clock_{self.domain_id}")
        self.ready = Readiness(self, self.client, self.launcher, self.record)
        while True:
            self.ready.starting = True
            try:
                self._wait_brought_up()
                self.up = True
                return
            except TrialError as err:
                if not self.ready.died():
                    self._check_alive()
                    raise GraphFailed(str(err)) from None
            finally:
                self.ready.starting = False  # each replacement waited for by itself
            self.heal()  # (GraphFailed once a role has died too often)

    def _wait_brought_up(self) -> None:
        """Until every process is up and the command path linked; TrialError if one died."""
        self.client.wait_ready(timeout=30.0, abandon=self.ready.died)
        self.ready.wait_links("controller", {})
        for role in ("diagnoser", "prognoser"):
            if role in self.nodes:
                self.ready.wait_up(role, set())
        if self.record:
            self.ready.wait_recorder()
        if self.live is not None:
            self.ready.wait_live()
        self._name_author(set())
        if self.ready.died():
            raise TrialError(f"{', '.join(sorted(self.dead()))} died while the graph started")
        self._check_alive()

    def dead(self) -> dict[str, int]:
        return self.launcher.dead()

    def _check_alive(self) -> None:
        self.launcher.check_alive()

    def _launch(self, role: str, resume: dict | None = None) -> None:
        self.launcher.launch(role, self.condition, self.params[role], resume)

    def _name_author(self, before: set[bytes]) -> None:
        """Tell the plant whose commands count (``Readiness.author``)."""
        self.author = self.ready.author(before)
        self.client.set_remote_parameters("plant", {"command_author": self.author}, parameters.PLANT)

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop everything, the recorder last so it keeps the final events; ``died`` keeps
        the exit codes of the nodes that had died before they were asked to stop."""
        with interrupts_held():
            self.died = self.dead()
            try:
                if self.session is not None:
                    self.session.close()
            finally:
                self.session = None
                stop_together([self.nodes[role] for role in
                               ("controller", "estimator", "diagnoser", "prognoser",
                                "fault_injector",
                                "plant", "live") if role in self.nodes])
                if "recorder" in self.nodes:
                    self.nodes["recorder"].stop()

    # --- healing -----------------------------------------------------------------------
    def heal(self) -> list[str]:
        """Start again every node of the graph found dead, in start order; what died, as
        'plant exited with -9'. A replacement that dies as it starts counts as a death too.
        GraphFailed when a role has died ``MAX_DEATHS`` times in this condition (naming it,
        with its log's last lines), or its replacement does not come up."""
        died = []
        for role in ROLES:
            while (node := self.nodes.get(role)) is not None and node.poll() is not None:
                code = node.stop()  # reaped, and what its middleware left in /dev/shm removed
                deaths = self.restarts[role] + 1
                if deaths >= MAX_DEATHS:
                    raise GraphFailed(f"{role} died {deaths} times in this condition (exit "
                                      f"{code}); its log ends: {self.launcher.tail(role)}")
                stalled = self.stalled.pop(role, None)
                died.append(f"{role} exited with {code}" if stalled is None
                            else f"{role} stalled ({stalled}) and was killed")
                self.restarts[role] = deaths
                if role == "recorder":  # what it had not written whole is not in the bag
                    flushed = self.client.recorder_flushed_ns(node.proc.pid)
                    lost = [trial for trial, end_ns in self.ends.items() if end_ns > flushed]
                    self.next_trial = min([self.next_trial, *lost])
                try:
                    self._restart(role)
                except TrialError as err:
                    if self.nodes[role].poll() is not None:
                        continue  # it died again as it started: counted at the next turn
                    self._check_alive()
                    raise GraphFailed(str(err)) from None
        if died:
            self.why, self._nodes_next = "; ".join(died), None
        return died

    def _restart(self, role: str) -> None:
        """``role`` in a new process, told what it continues from, once it is up (a fault
        injector: once it has announced its first scenario, which the next trial needs)
        and, on the command path, linked (a new controller: the plant told its author
        again)."""
        before = self.ready.counts()
        writers = set(writers_of(self.client, OUTPUTS[role]))
        announced = self.client.announced_scenario
        self._launch(role, self._resume(role))
        self.ready.wait_up(role, writers)
        if role == "fault_injector" and not wait_for(
                lambda: self.client.announced_scenario > announced
                or self.nodes[role].poll() is not None, 30.0):
            raise TrialError("the new fault injector announced no scenario within 30 s")
        if role in LINKS:
            self.ready.wait_links(role, {k: v for k, v in before.items()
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
        if role == "recorder":  # (one that died before it began its bag begins it)
            return {"continue_bag": BagWriter.holds_bag(self.bag), "after_ns": latest}
        if role in ("estimator", "diagnoser", "prognoser") and role in self.values:
            return {"after_ns": latest}
        return {}  # a controller follows the trials from the plant's history

    def _plant_seed(self, trial: int) -> int:
        """Trial ``trial``'s plant seed: the campaign seed plus its number."""
        return int(self.values["plant"]["seed"]) + trial

    def _rewind(self, trial: int) -> None:
        """Trial ``trial`` again from the nodes that live on: the plant's seed and number,
        and the fault injector's draw (announced at once, with a new scenario id)."""
        client = self.client
        client.set_remote_parameters("plant", {"seed": self._plant_seed(trial), "next_trial": trial},
                              parameters.PLANT)
        announced = client.announced_scenario
        client.set_remote_parameters("fault_injector", {"first_draw": trial},
                              parameters.FAULT_INJECTOR)
        if not wait_for(lambda: client.announced_scenario > announced, 10.0):
            raise TrialError(f"the fault injector did not announce trial {trial}'s scenario")

    def start_at(self, trial: int, after_ns: int, after_scenario_id: int) -> None:
        """The condition's trials from ``trial`` on, after sim time ``after_ns`` and with
        scenario ids above ``after_scenario_id``: a condition that grew, whose bag holds
        the trials before it (stamps and ids only grow in a bag)."""
        client = self.client
        try:
            client.set_remote_parameters("plant", {"clock_after_ns": after_ns,
                                            "seed": self._plant_seed(trial),
                                            "next_trial": trial}, parameters.PLANT)
            announced = client.announced_scenario
            client.set_remote_parameters("fault_injector", {
                "first_draw": trial,
                "first_scenario_id": max(after_scenario_id, announced) + 1},
                parameters.FAULT_INJECTOR)
            if not wait_for(lambda: client.announced_scenario > announced, 10.0):
                raise TrialError(f"the fault injector did not announce trial {trial}'s "
                                 "scenario")
        except TrialError as err:
            self._check_alive()
            raise GraphFailed(str(err)) from None
        self.next_trial = self.returned = self._nodes_next = trial

    # --- the next condition ------------------------------------------------------------
    def switch(self, condition: Condition, directory, bag=None) -> None:
        """Serve ``condition`` next, into ``directory`` (its bag ``bag``, by default
        ``directory / "bag"``): parameters set where the nodes can take them, processes
        started only where they cannot (the module says which). The recorder first gets
        everything of the last trial, then opens the next bag, so no message lands in
        another condition's bag; GraphFailed if a node refuses."""
        if self.user_params:
            raise ValueError("a graph started with a user's params file serves one condition")
        self.settle()  # the last condition's trials whole in its bag, every node alive
        previous, client = self.condition, self.client
        try:
            self._configure(condition, directory, bag)
            tables = self._tables(condition)
            if self.record:
                client.set_remote_parameters("recorder", self.values["recorder"], RECORDER_PARAMETERS)
            client.set_remote_parameters("plant", {**self.values["plant"],
                                            "command_author": self.author}, tables["plant"])
            client.new_run(self.condition.name)
            announced = client.announced_scenario
            client.set_remote_parameters("fault_injector", self.values["fault_injector"],
                                  tables["fault_injector"])  # it announces the first scenario
            if not wait_for(lambda: client.announced_scenario > announced, 10.0):
                raise TrialError("the fault injector announced no scenario for the new run")
            # New processes only now, told to follow the trials after the last stamp seen:
            # the plant's and the announcements' histories still hold the earlier run's.
            self._switch_estimator(previous)
            self._switch_diagnoser(previous)
            self._switch_prognoser(previous)
            self._switch_controller(previous)
            self._check_alive()
        except TrialError as err:
            self._check_alive()
            raise GraphFailed(str(err)) from None

    def _tables(self, condition: Condition) -> dict:
        """Every node's parameter table, the values resolved over it (so a parameter the
        previous condition set and this one leaves at its default is set back to it)."""
        tables = {"plant": parameters.PLANT, "fault_injector": parameters.FAULT_INJECTOR,
                  "estimator": ESTIMATOR, "diagnoser": DIAGNOSER, "prognoser": PROGNOSER}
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
            self.client.set_remote_parameters("estimator", self.values["estimator"], ESTIMATOR)
            return
        if "estimator" in self.nodes:
            self.nodes.pop("estimator").stop()
        if self.params["estimator"]:
            self._launch("estimator", self._resume("estimator"))  # the new run's only
            self.client.parameter_service("estimator")  # it is up

    def _switch_diagnoser(self, previous: Condition) -> None:
        ours = {c.diagnosis.by_diagnoser and not c.diagnoser_command
                for c in (previous, self.condition)}
        if ours == {True}:
            self.client.set_remote_parameters("diagnoser", self.values["diagnoser"], DIAGNOSER)
            return
        writers = set(writers_of(self.client, protocol.DIAGNOSIS))
        if "diagnoser" in self.nodes:
            self.nodes.pop("diagnoser").stop()
        if self.condition.diagnosis.by_diagnoser:
            self._launch("diagnoser", self._resume("diagnoser"))  # the new run's only
            self.ready.wait_up("diagnoser", writers)

    def _switch_prognoser(self, previous: Condition) -> None:
        """Ours takes the next condition's parameters (a twin of another controller is
        built at its next trial) where it reads the same measurements (a subscription);
        a user's, or none, is a process of its own."""
        topic = "measurement_topic"
        if (previous.prognoser, self.condition.prognoser) == ("ours", "ours") and \
                previous.prognoser_params(0)[topic] == self.values["prognoser"][topic]:
            self.client.set_remote_parameters("prognoser", self.values["prognoser"], PROGNOSER)
            return
        writers = set(writers_of(self.client, protocol.PROGNOSIS))
        if "prognoser" in self.nodes:
            self.nodes.pop("prognoser").stop()
        if self.condition.prognoser != "none":
            self._launch("prognoser", self._resume("prognoser"))  # the new run's only
            self.ready.wait_up("prognoser", writers)

    def _switch_controller(self, previous: Condition) -> None:
        condition = self.condition
        if self.same_processes(previous, condition) and self.nodes["controller"].poll() is None:
            # its kind, executable and subscriptions: only its parameters differ
            self.client.set_remote_parameters(condition.controller, self.values[condition.controller],
                                       registry.parameters(condition.controller))
            return
        before = self.ready.counts()  # matches ever, of the topics this condition has
        writers = set(writers_of(self.client, protocol.VALVE_CMD))
        previous_controller = self.nodes.pop("controller")
        previous_controller.interrupt()  # it stops while the next one starts
        self._launch("controller")
        try:
            self.ready.wait_links("controller", before)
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
        assert result is not None  # it ran the trial asked for: next_trial never passes it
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
                            or flushed(), RECORDER_STALL_S):
                self._kill_stalled("recorder", f"wrote no trial whole in {RECORDER_STALL_S:g} s")
            if recorder.poll() is None:
                return

    def _kill_stalled(self, role: str, why: str) -> None:
        """Kill a node that lives but has stopped doing its work, so that the next heal
        replaces it as it replaces a dead one (and the trials it lost run again). Seen:
        a recorder that received nothing more after another node was SIGKILLed, as Fast
        DDS's shared-memory transport can leave a reader's port (eProsima/Fast-DDS#5469)."""
        node = self.nodes[role]
        self.stalled[role] = why
        try:
            os.killpg(node.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass  # it died meanwhile: the heal counts it all the same
        node.proc.wait()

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
                return TrialResult.refused(started, refusal, restart_ms=restart_ms)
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
        end_ns = int(ended["stamp_ns"])
        self._wait_followers(trial, end_ns)
        self.client.forget_before(trial)
        self.last_end_ns = self.ends[trial] = end_ns
        return TrialResult.ended(ended, restart_ms=restart_ms)

    def _wait_followers(self, trial: int, end_ns: int) -> None:
        """Until each follower of the graph (the estimator, the diagnoser, the prognoser)
        has said its word on the trial's last measurement, stamped ``end_ns``. They answer
        no command, so the plant waits for none of them, and a follower drops what it has
        not yet said of a trial once the next one starts: its output of the last
        measurement went missing from the bag when its inputs came after the next trial's
        start. One that died before it leaves the trial short: it runs again."""
        ours = {"estimator": True, "diagnoser": not self.condition.diagnoser_command,
                "prognoser": self.condition.prognoser == "ours"}
        for role, is_ours in ours.items():
            if role not in self.nodes:
                continue
            topic = OUTPUTS[role]
            wait = FOLLOWER_WAIT["ours" if is_ours else "user"]
            deadline = time.monotonic() + wait
            while not self.client.wait_said(topic, end_ns, 0.2) and not self.dead() and \
                    time.monotonic() < deadline:
                pass
            if self.dead():
                raise _NodeDied
            if is_ours and self.client.said_ns[topic] < end_ns:
                raise GraphFailed(f"the {role} said nothing of trial {trial}'s last "
                                  f"measurement within {wait:.0f} s")
