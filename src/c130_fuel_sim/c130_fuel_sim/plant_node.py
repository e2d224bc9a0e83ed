"""The plant node: owns the true state of a ``FuelPlant`` and steps it over DDS.

Time (model.md, "Time"): the plant takes substeps of ``dt`` and measures every
``control_period``; a command applies from the first substep at or after its due time
(its measurement's time plus ``command_delay``, plus ``compute_scale`` times the
controller's own decision time, which it reports on /controller/decisions), and
/fuel/applied records when each did. In ``lockstep`` it publishes the measurement at
``t_k``, waits for the command that answers it (or holds the valves when
``command_timeout`` passes: a missed deadline), then takes the period's substeps. In
``realtime`` a wall-clock timer takes a substep every ``dt / rate`` wall seconds (``rate``
sim seconds a wall second); a command applies at the first substep after it arrives (and
its delay), and a measurement whose command has not come when the next is taken is a
missed deadline. It publishes the true levels, the applied valves and the imbalance of
every substep, the measurement, the clock and the faults' true magnitudes (/fuel/health)
of every control period.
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
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from . import cdr, contract, fuel_system, helptext, messages, model, parameters, protocol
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
                                      protocol.DIAGNOSIS, protocol.ESTIMATED_LEVELS,
                                      protocol.PROGNOSIS)}
        self.command_sub = self.create_subscription(  # each command with its writer
            JointState, protocol.VALVE_CMD, self.author.on_sample, contract.OPEN_QOS,
            raw=True, callback_group=TakenWithWriter(),
            event_callbacks=SubscriptionEventCallbacks(matched=self._on_command_matched))
        self.create_subscription(DiagnosticArray, protocol.LEAK, self._on_leak,
                                 contract.NEWEST_QOS)
        # a command's charged compute is its decision's time, reported beside it
        self.create_subscription(JointState, protocol.DECISIONS, self._on_decision,
                                 contract.OPEN_QOS)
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
        self.rejected: Counter[str] = Counter()
        self.ignored_after_end = 0
        self.deadline = None
        self.ticker = None
        self.command_publishers = 0     # matched by our command reader, as DDS last said
        self.command_matches = 0        # matches ever made: grows with every new publisher
        self.measured_at = 0.0          # wall time the current step's measurement went out
        self.foreign: Counter[str] = Counter()  # commands refused, by writer
        self.decision_ms: dict[int, float] = {}  # decisions' times, by the stamp answered
        self.waiting: tuple[np.ndarray, int] | None = None  # a command owed its decision
        self.published = 0  # substeps of the trial published
        self.applied_sent = 0  # commands whose /fuel/applied record went out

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
        self.period = self._param("control_period") or self.dt
        self.delay, self.scale = self._param("command_delay"), self._param("compute_scale")
        noise = NoiseSpec(self._param("noise_sigma"), self._param("noise_mode"))
        seed, self._next_seed = self._next_seed, self._next_seed + 1
        self.plant = FuelPlant(noise=noise, plant_dt=self.dt, scenario=self.scenario,
                               seed=seed, control_period=self.period)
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
        self.decision_ms, self.waiting = {}, None
        self.published = self.applied_sent = 0
        self.account = TrialAccount(self.run, self.trial, seed, self.scenario, self.scenario_id,
                                    noise, self.mode, self.dt, self.period, self.delay,
                                    self.scale, bool(self.author.name),
                                    matched=self.command_publishers)
        self._publish_event(self.account.started(self.now_ns))
        self._publish_state()
        if self.mode == "lockstep":
            self.deadline = self.create_timer(self._param("command_timeout"), self._on_deadline)
        else:
            self.ticker = self.create_timer(self.dt / self._param("rate"), self._on_tick)
        return (f"trial {self.trial} started: seed {seed}, {self.scenario}, scenario "
                f"{self.scenario_id}")

    def _stop_timers(self) -> None:
        for timer in (self.deadline, self.ticker):
            if timer is not None:
                self.destroy_timer(timer)
        self.deadline = self.ticker = None

    def _advance(self, valves, charged: float = 0.0) -> None:
        """Lockstep: the command answering the current measurement, then the period."""
        self.held_valves = valves
        self.plant.step(valves, self.delay, charged)
        self._after_substeps()
        if self.deadline is not None and self._running:
            self.deadline.reset()

    def _after_substeps(self) -> None:
        """What the substeps taken say: their states, the measurement at a period's end,
        the commands that applied, and the trial's end."""
        plant = self.plant
        self.account.steps, self.account.substeps = plant.step_index, plant.substep
        self.now_ns = self._ns(plant.time)
        self._publish_state()
        self._publish_applied(final=plant.done)
        if plant.done:
            self._stop_timers()
            self._publish_event(self.account.completed(self.now_ns, plant.series))

    def _ns(self, time_s: float) -> int:
        """A time of the trial as its stamp."""
        return self.trial_start_ns + round(time_s * 1e9)

    @property
    def _running(self) -> bool:
        return self.plant is not None and not self.plant.done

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
        answered = protocol.stamp_ns(msg.header.stamp)
        self.account.last_command_ns = answered
        self.account.authors.add(gid)
        self.account.response_ms.append((time.perf_counter() - self.measured_at) * 1e3)
        if self.mode == "realtime":
            self.held_valves = valves
            self.plant.command(valves, self.delay, (answered - self.trial_start_ns) / 1e9,
                               self._charged(answered))
        elif self.scale and answered not in self.decision_ms:
            self.waiting = (valves, answered)  # its decision's time is still to come
        else:
            self._advance(valves, self._charged(answered))

    def _charged(self, answered_ns: int) -> float:
        """The compute charged to the command answering ``answered_ns``: ``compute_scale``
        times its decision's seconds (0 without a scale, or without a decision)."""
        return self.scale * self.decision_ms.pop(answered_ns, 0.0) / 1e3

    def _on_decision(self, msg: JointState) -> None:
        """A decision's time, for the compute charged to its command."""
        if not self.scale or self.plant is None:
            return
        try:
            spent = protocol.read_channels(msg, protocol.DECISION_CHANNELS)
        except ValueError:
            return  # not ours to judge: the evaluation reads what it can of decisions
        answered = protocol.stamp_ns(msg.header.stamp)
        self.decision_ms[answered] = float(spent[1])
        if self.waiting is not None and self.waiting[1] == answered and self._running:
            valves, _ = self.waiting
            self.waiting = None
            self._advance(valves, self._charged(answered))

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
        oldest_ns = now_ns if self.mode == "lockstep" else \
            max(start_ns, self.account.last_command_ns)
        if answered_ns < oldest_ns:
            raise protocol.CommandRejected("stale_stamp", f"{answered_ns} ns < {oldest_ns} ns")

    def _on_deadline(self) -> None:
        if self.waiting is not None:  # the command came, its decision's time did not
            valves, self.waiting = self.waiting[0], None
            self._advance(valves)
            return
        self.account.missed_deadlines += 1
        self.get_logger().warning(f"missed deadline at step {self.plant.step_index}: "
                                  "valves held", throttle_duration_sec=5.0)
        self._publish_diagnostics(level=messages.WARN)
        self._advance(self.held_valves)

    def _on_tick(self) -> None:
        """Realtime: one substep; at a period's end, a measurement (and a missed deadline
        when the last one's command has not come)."""
        plant = self.plant
        measured_ns = self._ns(plant.substep // plant.substeps * self.period)
        plant.advance(plant.substep + 1)
        if plant.at_measurement and self.account.last_command_ns < measured_ns:
            self.account.missed_deadlines += 1
        self._after_substeps()

    # --- publishing --------------------------------------------------------------------
    def _reject(self, reason: str, detail: str) -> None:
        self.rejected[reason] += 1
        if self.account is not None:
            self.account.rejected_commands += 1
        self.get_logger().warning(f"rejected {detail}", throttle_duration_sec=5.0)
        self._publish_diagnostics(level=messages.WARN)

    def _publish_state(self) -> None:
        """The substeps not published yet: at a measurement its reading first (the
        controller can decide while the rest goes out), the clock and the faults' health,
        then each substep's true levels, the valves applied in it and its imbalance (each
        encoded by the codec: ``cdr``)."""
        plant, pub = self.plant, self._pub
        frame = protocol.trial_frame(self.trial, self.run, self.trial_start_ns)
        if plant.at_measurement:
            now_ns = self.now_ns
            pub[protocol.LEVELS].publish(cdr.encode_channels(now_ns, fuel_system.TANKS,
                                                             plant.measure(), frame))
            self.measured_at = time.perf_counter()
            pub[protocol.CLOCK].publish(cdr.encode_clock_at(now_ns))
            pub[protocol.HEALTH].publish(cdr.encode_channels(
                now_ns, plant.scenario.health_channels(), plant.health(), frame))
        for substep in range(self.published, plant.substep + 1):
            stamp_ns, levels = self._ns(substep * self.dt), plant.series[substep]
            valves = plant.valve_series[substep - 1] if substep else plant.valves * 0.0
            pub[protocol.TRUE_LEVELS].publish(cdr.encode_channels(stamp_ns, fuel_system.TANKS,
                                                                  levels, frame))
            pub[protocol.VALVES].publish(cdr.encode_channels(stamp_ns, fuel_system.VALVES,
                                                             valves, frame))
            pub[protocol.IMBALANCE].publish(cdr.encode_channels(
                stamp_ns, protocol.IMBALANCE_CHANNELS, [model.imbalance(levels)], frame))
        self.published = plant.substep + 1

    def _publish_applied(self, final: bool) -> None:
        """/fuel/applied for each command that applied (with the trial's end, those that
        never did), in the order they were decided."""
        commands = self.plant.commands
        frame = protocol.trial_frame(self.trial, self.run, self.trial_start_ns)
        while self.applied_sent < len(commands) and (
                final or commands[self.applied_sent].applied is not None):
            command = commands[self.applied_sent]
            self._pub[protocol.APPLIED].publish(cdr.encode_channels(
                self._ns(command.decided), protocol.APPLIED_CHANNELS,
                protocol.applied_record(command), frame))
            self.applied_sent += 1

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
