"""The plant node: owns the true state of a ``FuelPlant`` and steps it over DDS.

In ``lockstep`` it publishes step k, waits for the command that answers step k (or
holds the valves when ``command_timeout`` passes: a missed deadline), then steps. In
``realtime`` a wall-clock timer steps at ``rate`` with the latest accepted command (a tick
before the command answering the step is a missed deadline).
Parameters are read at every reset, so a change takes effect from the next trial.

With ``command_author`` set, only that node's writers command the valves: each command's
writer is the DDS writer it came from (``writers.take_with_writer``), named by the graph;
any other writer's commands are refused and counted per writer. Without one, a trial in
which more than one writer was matched on the command topic is marked contested.
"""
from __future__ import annotations

import os
import time
from collections import Counter

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from . import contract, helptext, metrics, model, parameters
from .node_support import ContractNode, declare_params, run_node
from .plant import FuelPlant, NoiseSpec
from .writers import TakenWithWriter, full_name, writers_of

PARAMETERS = parameters.PLANT
#: Seconds a command waits for the graph to name its writer's node before the writer is
#: taken for a stranger (DDS discovers a writer a moment before it learns its node).
UNNAMED_S = 5.0


class PlantNode(ContractNode):
    def __init__(self, **kwargs):
        super().__init__("plant", **kwargs)
        declare_params(self, PARAMETERS)
        self._next_seed = self.get_parameter("seed").value
        self._next_trial = self.get_parameter("next_trial").value
        self.author = self._author()
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self._pub = {topic: self.create_publisher(msg_type, topic, qos)
                     for topic, (msg_type, qos) in contract.TOPICS.items()
                     if topic not in (contract.VALVE_CMD, contract.DECISIONS, contract.LEAK,
                                      contract.DIAGNOSIS)}
        self.command_sub = self.create_subscription(  # each command with its writer
            JointState, contract.VALVE_CMD, self._on_command_sample, contract.OPEN_QOS,
            raw=True, callback_group=TakenWithWriter(),
            event_callbacks=SubscriptionEventCallbacks(matched=self._on_command_matched))
        self.create_subscription(DiagnosticArray, contract.LEAK, self._on_leak,
                                 contract.LATCHED_QOS)
        self.create_service(Trigger, "~/reset", self._on_reset)

        self.plant: FuelPlant | None = None
        self.mode, self.dt = self._param("mode"), self._param("dt")
        self.trial = -1
        self.run = self._param("run")
        # Sim time (the stamps) only grows, over runs and changes of dt too: it never jumps
        # back, and readers order trials by their stamps; a plant that replaces a dead one
        # goes on after the stamps its predecessor published.
        self.now_ns = max(0, self._param("clock_after_ns"))  # the stamp of the current state
        self.started_once = self._param("clock_after_ns") >= 0
        self.trial_start_ns = 0
        self.scenario, self.scenario_id = model.NO_FAULT, -1
        self.held_valves = np.zeros(model.N_TANKS)
        self.last_command_ns = -1
        self.rejected: Counter[str] = Counter()
        self.missed_deadlines = 0       # in the current trial
        self.trial_rejected = 0         # in the current trial
        self.ignored_after_end = 0
        self.deadline = None
        self.ticker = None
        self.command_publishers = 0     # matched by our command reader, as DDS last said
        self.command_matches = 0        # matches ever made: grows with every new publisher
        self.measured_at = 0.0          # wall time the current step's measurement went out
        self.response_ms: list[float] = []  # of each answered step of the current trial
        self.trial_levels: list[np.ndarray] = []  # the true states of the current trial
        self.writers: dict[bytes, str] = {}   # command writers' GIDs -> their nodes
        self.unplaced: list[tuple[bytes, bytes]] = []  # commands whose writer is not known yet
        self.unplaced_since = 0.0
        self.place_timer = None
        self.foreign: Counter[str] = Counter()  # commands refused, by writer
        self.trial_foreign: Counter[str] = Counter()  # the same, in the current trial
        self.trial_authors: set[bytes] = set()  # writers whose commands the trial took
        self.trial_matched = 0          # the most command writers matched in the trial

    # --- trials ------------------------------------------------------------------------
    def _on_parameters_set(self, parameters) -> None:
        names = {parameter.name: parameter.value for parameter in parameters}
        if "seed" in names:
            self._next_seed = names["seed"]
        if "next_trial" in names:
            self._next_trial = names["next_trial"]
        elif "run" in names and names["run"] != self.run:
            self._next_trial = 0  # a new run numbers its trials from 0
        if "command_author" in names:
            self.author = self._author()

    def _author(self) -> str:
        name = self._param("command_author")
        return full_name(name) if name else ""

    def _param(self, name):
        return self.get_parameter(name).value

    def start_trial(self) -> str:
        if self.plant is not None and not self.plant.done:
            self._publish_event(contract.TRIAL_ENDED, outcome="aborted")
        self._stop_timers()
        self.mode = self._param("mode")
        self.dt = self._param("dt")
        noise = NoiseSpec(self._param("noise_sigma"), self._param("noise_mode"))
        seed, self._next_seed = self._next_seed, self._next_seed + 1
        self.plant = FuelPlant(noise=noise, dt=self.dt, scenario=self.scenario, seed=seed)
        self.run = self._param("run")
        self.trial, self._next_trial = self._next_trial, self._next_trial + 1
        # the previous trial's last state: an answer to it that comes once this trial has
        # started is late, not bad input (the controller saw the state before the end)
        self.previous_final_ns = self.now_ns if self.started_once else None
        if self.started_once:  # a trial never reuses a stamp
            self.now_ns += round(self.dt * 1e9)
        self.started_once = True
        self.trial_start_ns = self.now_ns
        self.held_valves = np.zeros(model.N_TANKS)
        self.last_command_ns = -1
        self.missed_deadlines = self.trial_rejected = 0
        self.response_ms = []
        self.trial_levels = []
        self.trial_foreign, self.trial_authors = Counter(), set()
        self.trial_matched = self.command_publishers
        self._publish_event(contract.TRIAL_STARTED)
        self._publish_state()
        if self.mode == "lockstep":
            self.deadline = self.create_timer(self._param("command_timeout"), self._on_deadline)
        else:
            self.ticker = self.create_timer(1.0 / self._param("rate"), self._on_tick)
        return (f"trial {self.trial} started: seed {seed}, {self.scenario}, scenario "
                f"{self.scenario_id}")

    def _stop_timers(self) -> None:
        for timer in (self.deadline, self.ticker):
            if timer is not None:
                self.destroy_timer(timer)
        self.deadline = self.ticker = None

    def _advance(self, valves) -> None:
        self.held_valves = valves
        self.plant.step(valves)
        self.now_ns = self.trial_start_ns + round(self.plant.step_index * self.dt * 1e9)
        self._publish_state()
        if self.plant.done:
            self._stop_timers()
            self._publish_event(contract.TRIAL_ENDED, outcome="completed",
                                **self._metrics())
        elif self.deadline is not None:
            self.deadline.reset()

    @property
    def _running(self) -> bool:
        return self.plant is not None and not self.plant.done

    @property
    def _stamp(self):
        return contract.time_of(self.now_ns)

    # --- callbacks ---------------------------------------------------------------------
    def _on_reset(self, request, response):
        if self.scenario_id < 0:
            response.success = False
            response.message = f"no leak scenario has arrived on {contract.LEAK} yet"
        else:
            response.success = True
            response.message = self.start_trial()
        return response

    def _on_leak(self, msg: DiagnosticArray) -> None:
        """A new scenario takes effect at the next trial, never in the middle of one."""
        values = contract.find_status(msg, contract.LEAK_STATUS)
        try:
            if values is None:
                raise ValueError("no 'leak' status in the message")
            self.scenario, self.scenario_id = contract.parse_leak(values)
        except ValueError as err:
            self._reject("leak_message", str(err))
            return
        self._publish_diagnostics()
        if self.plant is None and self._param("autostart"):
            self.start_trial()

    def _on_command_sample(self, data: bytes, gid: bytes) -> None:
        """A command with its writer's GID: its writer's node decides whether it counts."""
        if not self.author:
            self._on_command(deserialize_message(data, JointState), gid)
            return
        self.unplaced.append((data, gid))
        self._place_commands()

    def _place_commands(self) -> None:
        """Each waiting command, in order, once the graph names its writer (a writer's node
        can reach the graph a moment after its first sample): the author's are taken, any
        other's refused; unnamed for ``UNNAMED_S``, a writer is a stranger."""
        if self.unplaced and self.place_timer is None:
            self.unplaced_since = time.monotonic()
        while self.unplaced:
            data, gid = self.unplaced[0]
            if gid not in self.writers:
                self.writers.update(writers_of(self, contract.VALVE_CMD))
            writer = self.writers.get(gid)
            if writer is None and time.monotonic() - self.unplaced_since < UNNAMED_S:
                if self.place_timer is None:
                    self.place_timer = self.create_timer(0.01, self._place_commands)
                return
            self.unplaced.pop(0)
            if writer == self.author:
                self._on_command(deserialize_message(data, JointState), gid)
            else:
                self._refuse_foreign(writer or f"an unnamed writer {gid.hex()}")
            self.unplaced_since = time.monotonic()
        if self.place_timer is not None:
            self.destroy_timer(self.place_timer)
            self.place_timer = None

    def _refuse_foreign(self, writer: str) -> None:
        """Counted per writer; one line names each writer, the first time."""
        if not self.foreign[writer]:
            self.get_logger().warning(
                f"refused the valve commands of {writer}: only {self.author}'s count "
                "(command_author); counted as rejected_foreign")
        self.foreign[writer] += 1
        if self._running:
            self.trial_foreign[writer] += 1
        self._publish_diagnostics(level=DiagnosticStatus.WARN)

    def _on_command(self, msg: JointState, gid: bytes = b"") -> None:
        try:
            valves = contract.parse_valve_command(msg)
            self._check_stamp(contract.stamp_ns(msg.header.stamp))
        except contract.CommandRejected as err:
            if err.reason == "after_end":
                self.ignored_after_end += 1
            else:
                self._reject(err.reason, str(err))
            return
        self.last_command_ns = contract.stamp_ns(msg.header.stamp)
        self.trial_authors.add(gid)
        self.response_ms.append((time.perf_counter() - self.measured_at) * 1e3)
        if self.mode == "lockstep":
            self._advance(valves)
        else:
            self.held_valves = valves

    def _on_command_matched(self, info) -> None:
        """A command publisher came or went: say so, so a client can wait for its controller
        to be connected before a trial (a command sent before the match would be lost)."""
        self.command_publishers, self.command_matches = info.current_count, info.total_count
        if self._running:
            self.trial_matched = max(self.trial_matched, info.current_count)
        self.writers = writers_of(self, contract.VALVE_CMD)
        self._publish_diagnostics()

    def _check_stamp(self, answered_ns: int) -> None:
        if self.plant is None:
            raise contract.CommandRejected("no_trial", "no trial has started")
        now_ns = self.now_ns
        if not self._running:
            if answered_ns == now_ns:
                raise contract.CommandRejected("after_end", "answers the final state")
            raise contract.CommandRejected("no_trial", "the trial has ended")
        if answered_ns > now_ns:
            raise contract.CommandRejected("future_stamp", f"{answered_ns} ns > now {now_ns} ns")
        if answered_ns == self.previous_final_ns:
            raise contract.CommandRejected("after_end", "answers the previous trial's final state")
        start_ns = self.trial_start_ns
        oldest_ns = now_ns if self.mode == "lockstep" else max(start_ns, self.last_command_ns)
        if answered_ns < oldest_ns:
            raise contract.CommandRejected("stale_stamp", f"{answered_ns} ns < {oldest_ns} ns")

    def _on_deadline(self) -> None:
        self.missed_deadlines += 1
        self.get_logger().warning(f"missed deadline at step {self.plant.step_index}: "
                               "valves held", throttle_duration_sec=5.0)
        self._publish_diagnostics(level=DiagnosticStatus.WARN)
        self._advance(self.held_valves)

    def _on_tick(self) -> None:
        if self.last_command_ns < self.now_ns:  # nothing answered this step in time
            self.missed_deadlines += 1
        self._advance(self.held_valves)

    # --- publishing --------------------------------------------------------------------
    def _reject(self, reason: str, detail: str) -> None:
        self.rejected[reason] += 1
        self.trial_rejected += 1
        self.get_logger().warning(f"rejected {detail}", throttle_duration_sec=5.0)
        self._publish_diagnostics(level=DiagnosticStatus.WARN)

    def _publish_state(self) -> None:
        """The measurement first: the controller can decide while the rest goes out."""
        stamp, levels = self._stamp, self.plant.levels
        self.trial_levels.append(levels)
        frame = contract.trial_frame(self.trial, self.run, self.trial_start_ns)
        self._pub[contract.LEVELS].publish(contract.levels_msg(stamp, self.plant.measure(),
                                                               frame))
        self.measured_at = time.perf_counter()
        self._pub[contract.CLOCK].publish(Clock(clock=stamp))
        self._pub[contract.TRUE_LEVELS].publish(contract.levels_msg(stamp, levels, frame))
        self._pub[contract.VALVES].publish(contract.valves_msg(stamp, self.plant.valves, frame))
        self._pub[contract.IMBALANCE].publish(contract.channels_msg(
            stamp, contract.IMBALANCE_CHANNELS, [model.imbalance(levels)], frame))

    def _metrics(self) -> dict[str, str]:
        """The trial's imbalances and stranded fuel (``metrics``, on its true levels), to
        the last bit: what a campaign reads without collecting every state."""
        found = metrics.trial_metrics(np.array(self.trial_levels))
        return {name: repr(found[name]) for name in contract.END_METRICS}

    def _trial_fields(self) -> dict:
        plant = self.plant
        return {"run": self.run, "trial": self.trial, "seed": plant.seed,
                **contract.scenario_fields(plant.scenario), "scenario_id": self.scenario_id,
                "noise_sigma": plant.noise.sigma, "noise_mode": plant.noise.mode,
                "mode": self.mode, "dt": plant.dt, "steps": plant.step_index,
                "missed_deadlines": self.missed_deadlines,
                "rejected_commands": self.trial_rejected,
                "rejected_foreign": sum(self.trial_foreign.values()),
                "foreign_writers": _per_writer(self.trial_foreign),
                "contested": self._contested(),
                # wall ms from each step's measurement going out to its command coming in
                "response_ms": " ".join(f"{ms:.4f}" for ms in self.response_ms)}

    def _contested(self) -> str:
        """Why the trial's commands may not be its controller's alone ('' if they are):
        the commands it took came from more than one writer, or, with no author named,
        more than one writer was matched while it ran."""
        writers = len(self.trial_authors)
        if writers > 1:
            return f"commands from {writers} writers"
        if not self.author and self.trial_matched > 1:
            return f"{self.trial_matched} writers matched on {contract.VALVE_CMD}"
        return ""

    def _publish_event(self, event: str, **extra) -> None:
        self._pub[contract.TRIAL_EVENTS].publish(contract.status_array(
            self._stamp, contract.TRIAL_STATUS, event, {**self._trial_fields(), **extra}))
        self._publish_diagnostics()

    def _publish_diagnostics(self, level=DiagnosticStatus.OK) -> None:
        values = {"pid": os.getpid(), "trial": self.trial,
                  "armed_scenario": str(self.scenario), "armed_scenario_id": self.scenario_id,
                  "command_publishers": self.command_publishers,
                  "command_matches": self.command_matches,
                  "missed_deadlines": self.missed_deadlines,
                  "ignored_after_end": self.ignored_after_end,
                  "rejected_total": sum(self.rejected.values()),
                  "command_author": self.author,
                  "rejected_foreign": sum(self.foreign.values()),
                  "foreign_writers": _per_writer(self.foreign),
                  **{f"rejected_{reason}": self.rejected[reason]
                     for reason in contract.REJECTION_REASONS}}
        stamp = self._stamp if self.plant is not None else contract.sim_time(0, 1.0)
        self._pub[contract.DIAGNOSTICS].publish(contract.status_array(
            stamp, "plant", "commands rejected" if level != DiagnosticStatus.OK else "ok",
            values, level=level))


def _per_writer(counts: Counter) -> str:
    """``/rogue=12, /old_mpc=3``: refused commands by writer."""
    return ", ".join(f"{writer}={n}" for writer, n in sorted(counts.items()))


def main(args=None):
    run_node(PlantNode, "plant", args, about=helptext.summary(__doc__), table=PARAMETERS)
