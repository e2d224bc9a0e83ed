"""The plant node: owns the true state of a ``FuelPlant`` and steps it over DDS.

In ``lockstep`` it publishes step k, waits for the command that answers step k (or
holds the valves when ``command_timeout`` passes: a missed deadline), then steps. In
``realtime`` a wall-clock timer steps at ``rate`` with the latest accepted command (a tick
before the command answering the step is a missed deadline).
Parameters are read at every reset, so a change takes effect from the next trial.

With ``command_author`` set, only that node's writers command the valves
(``command_author.CommandAuthor``); any other writer's commands are refused and counted per
writer. Without one, a trial in which more than one writer was matched on the command
topic is marked contested. What a trial counts, and its events, are its
``trial_account.TrialAccount``.
"""
from __future__ import annotations

import os
import time
from collections import Counter

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.event_handler import SubscriptionEventCallbacks
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from . import contract, helptext, messages, model, parameters, protocol
from .command_author import CommandAuthor
from .contract_node import ContractNode
from .node_main import run_node
from .node_parameters import declare_params
from .plant import FuelPlant, NoiseSpec
from .trial_account import TrialAccount, per_writer
from .writers import TakenWithWriter

PARAMETERS = parameters.PLANT


class PlantNode(ContractNode):
    def __init__(self, **kwargs):
        super().__init__("plant", **kwargs)
        declare_params(self, PARAMETERS)
        self._next_seed = self.get_parameter("seed").value
        self._next_trial = self.get_parameter("next_trial").value
        self.author = CommandAuthor(self, self._on_command, self._refuse_foreign,
                                    self._param("command_author"))
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self._pub = {topic: self.create_publisher(msg_type, topic, qos)
                     for topic, (msg_type, qos) in contract.TOPICS.items()
                     if topic not in (protocol.VALVE_CMD, protocol.DECISIONS, protocol.LEAK,
                                      protocol.DIAGNOSIS)}
        self.command_sub = self.create_subscription(  # each command with its writer
            JointState, protocol.VALVE_CMD, self.author.on_sample, contract.OPEN_QOS,
            raw=True, callback_group=TakenWithWriter(),
            event_callbacks=SubscriptionEventCallbacks(matched=self._on_command_matched))
        self.create_subscription(DiagnosticArray, protocol.LEAK, self._on_leak,
                                 contract.NEWEST_QOS)
        self.create_service(Trigger, "~/reset", self._on_reset)

        self.plant: FuelPlant | None = None
        self.account: TrialAccount | None = None  # what the current trial counts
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
        self.ignored_after_end = 0
        self.deadline = None
        self.ticker = None
        self.command_publishers = 0     # matched by our command reader, as DDS last said
        self.command_matches = 0        # matches ever made: grows with every new publisher
        self.measured_at = 0.0          # wall time the current step's measurement went out
        self.trial_levels: list[np.ndarray] = []  # the true states of the current trial
        self.foreign: Counter[str] = Counter()  # commands refused, by writer

    # --- trials ------------------------------------------------------------------------
    def _on_parameters_set(self, parameters) -> None:
        names = {parameter.name: parameter.value for parameter in parameters}
        if "seed" in names:
            self._next_seed = names["seed"]
        if "next_trial" in names:
            self._next_trial = names["next_trial"]
        elif "run" in names and names["run"] != self.run:
            self._next_trial = 0  # a new run numbers its trials from 0
        if names.get("clock_after_ns", -1) >= 0:  # sim time never goes back
            self.now_ns = max(self.now_ns, names["clock_after_ns"])
            self.started_once = True
        if "command_author" in names:
            self.author.name_author(names["command_author"])
            if self.account is not None:
                self.account.author_named = bool(self.author.name)

    def _param(self, name):
        return self.get_parameter(name).value

    def start_trial(self) -> str:
        if self._running:
            self._publish_event(self.account.aborted(self.now_ns))
        self._stop_timers()
        self.mode = self._param("mode")
        self.dt = self._param("dt")
        noise = NoiseSpec(self._param("noise_sigma"), self._param("noise_mode"))
        seed, self._next_seed = self._next_seed, self._next_seed + 1
        self.plant = FuelPlant(noise=noise, plant_dt=self.dt, scenario=self.scenario, seed=seed)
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
        self.trial_levels = []
        self.account = TrialAccount(self.run, self.trial, seed, self.scenario, self.scenario_id,
                                    noise, self.mode, self.dt, bool(self.author.name),
                                    matched=self.command_publishers)
        self._publish_event(self.account.started(self.now_ns))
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
        self.account.steps = self.plant.step_index
        self.now_ns = self.trial_start_ns + round(self.plant.step_index * self.dt * 1e9)
        self._publish_state()
        if self.plant.done:
            self._stop_timers()
            self._publish_event(self.account.completed(self.now_ns, self.trial_levels))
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
            response.message = f"no leak scenario has arrived on {protocol.LEAK} yet"
        else:
            response.success = True
            response.message = self.start_trial()
        return response

    def _on_leak(self, msg: DiagnosticArray) -> None:
        """A new scenario takes effect at the next trial, never in the middle of one."""
        values = protocol.find_status(msg, protocol.LEAK_STATUS)
        try:
            if values is None:
                raise ValueError("no 'leak' status in the message")
            self.scenario, self.scenario_id = protocol.parse_leak(values)
        except ValueError as err:
            self._reject("leak_message", str(err))
            return
        self._publish_diagnostics()
        if self.plant is None and self._param("autostart"):
            self.start_trial()

    def _refuse_foreign(self, writer: str) -> None:
        """Counted per writer; one line names each writer, the first time."""
        if not self.foreign[writer]:
            self.get_logger().warning(
                f"refused the valve commands of {writer}: only {self.author.name}'s count "
                "(command_author); counted as rejected_foreign")
        self.foreign[writer] += 1
        if self._running:
            self.account.foreign[writer] += 1
        self._publish_diagnostics(level=messages.WARN)

    def _on_command(self, msg: JointState, gid: bytes = b"") -> None:
        try:
            valves = protocol.parse_valve_command(msg)
            self._check_stamp(protocol.stamp_ns(msg.header.stamp))
        except protocol.CommandRejected as err:
            if err.reason == "after_end":
                self.ignored_after_end += 1
            else:
                self._reject(err.reason, str(err))
            return
        self.last_command_ns = protocol.stamp_ns(msg.header.stamp)
        self.account.authors.add(gid)
        self.account.response_ms.append((time.perf_counter() - self.measured_at) * 1e3)
        if self.mode == "lockstep":
            self._advance(valves)
        else:
            self.held_valves = valves

    def _on_command_matched(self, info) -> None:
        """A command publisher came or went: say so, so a client can wait for its controller
        to be connected before a trial (a command sent before the match would be lost)."""
        self.command_publishers, self.command_matches = info.current_count, info.total_count
        if self._running:
            self.account.matched = max(self.account.matched, info.current_count)
        self.author.graph_changed()
        self._publish_diagnostics()

    def _check_stamp(self, answered_ns: int) -> None:
        if self.plant is None:
            raise protocol.CommandRejected("no_trial", "no trial has started")
        now_ns = self.now_ns
        if not self._running:
            if answered_ns == now_ns:
                raise protocol.CommandRejected("after_end", "answers the final state")
            raise protocol.CommandRejected("no_trial", "the trial has ended")
        if answered_ns > now_ns:
            raise protocol.CommandRejected("future_stamp", f"{answered_ns} ns > now {now_ns} ns")
        if answered_ns == self.previous_final_ns:
            raise protocol.CommandRejected("after_end", "answers the previous trial's final state")
        start_ns = self.trial_start_ns
        oldest_ns = now_ns if self.mode == "lockstep" else max(start_ns, self.last_command_ns)
        if answered_ns < oldest_ns:
            raise protocol.CommandRejected("stale_stamp", f"{answered_ns} ns < {oldest_ns} ns")

    def _on_deadline(self) -> None:
        self.account.missed_deadlines += 1
        self.get_logger().warning(f"missed deadline at step {self.plant.step_index}: "
                                  "valves held", throttle_duration_sec=5.0)
        self._publish_diagnostics(level=messages.WARN)
        self._advance(self.held_valves)

    def _on_tick(self) -> None:
        if self.last_command_ns < self.now_ns:  # nothing answered this step in time
            self.account.missed_deadlines += 1
        self._advance(self.held_valves)

    # --- publishing --------------------------------------------------------------------
    def _reject(self, reason: str, detail: str) -> None:
        self.rejected[reason] += 1
        if self.account is not None:
            self.account.rejected_commands += 1
        self.get_logger().warning(f"rejected {detail}", throttle_duration_sec=5.0)
        self._publish_diagnostics(level=messages.WARN)

    def _publish_state(self) -> None:
        """The measurement first: the controller can decide while the rest goes out."""
        stamp, levels = self._stamp, self.plant.levels
        self.trial_levels.append(levels)
        frame = protocol.trial_frame(self.trial, self.run, self.trial_start_ns)
        self._pub[protocol.LEVELS].publish(contract.levels_msg(stamp, self.plant.measure(),
                                                               frame))
        self.measured_at = time.perf_counter()
        self._pub[protocol.CLOCK].publish(Clock(clock=stamp))
        self._pub[protocol.TRUE_LEVELS].publish(contract.levels_msg(stamp, levels, frame))
        self._pub[protocol.VALVES].publish(contract.valves_msg(stamp, self.plant.valves, frame))
        self._pub[protocol.IMBALANCE].publish(contract.channels_msg(
            stamp, protocol.IMBALANCE_CHANNELS, [model.imbalance(levels)], frame))

    def _publish_event(self, event: messages.DiagnosticArray) -> None:
        self._pub[protocol.TRIAL_EVENTS].publish(contract.ros_message(event))
        self._publish_diagnostics()

    def _publish_diagnostics(self, level: int = messages.OK) -> None:
        values = {"pid": os.getpid(), "trial": self.trial,
                  "armed_scenario": str(self.scenario), "armed_scenario_id": self.scenario_id,
                  "command_publishers": self.command_publishers,
                  "command_matches": self.command_matches,
                  "missed_deadlines": self.account.missed_deadlines if self.account else 0,
                  "ignored_after_end": self.ignored_after_end,
                  "rejected_total": sum(self.rejected.values()),
                  "command_author": self.author.name,
                  "rejected_foreign": sum(self.foreign.values()),
                  "foreign_writers": per_writer(self.foreign),
                  **{f"rejected_{reason}": self.rejected[reason]
                     for reason in protocol.REJECTION_REASONS}}
        self._pub[protocol.DIAGNOSTICS].publish(contract.status_array(
            self.now_ns if self.plant is not None else 0, "plant",
            "commands rejected" if level != messages.OK else "ok", values, level=level))


def main(args=None):
    run_node(PlantNode, "plant", args, about=helptext.summary(__doc__), table=PARAMETERS)
