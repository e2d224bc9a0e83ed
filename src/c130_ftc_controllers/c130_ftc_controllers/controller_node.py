"""One node for every controller: ``ros2 run c130_ftc_controllers <name>``.

It follows the plant's trials from /trial/events (transient local, so a controller started
late or restarted mid-run still learns the current trial), predicts with the diagnosis
of the trial's scenario, and answers each measurement on /fuel/valve_cmd with the stamp
it answers, reporting on /controller/decisions what the decision cost. A measurement it
cannot place yet (its trial's start event, or its scenario's diagnosis, has not arrived)
waits until it can; a measurement no newer than the last one answered, or older than the
current trial's start, is dropped. Trials are ordered by their stamps, which only grow in
a plant's life; a measurement's frame names its run and trial (numbers start at 0 again
with each of the plant's runs).
"""
from __future__ import annotations

import os
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import PublisherEventCallbacks
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from c130_fuel_sim import cdr, contract, fuel_system, model, protocol
from c130_fuel_sim.contract_node import ContractNode
from c130_fuel_sim.node_main import run_node
from c130_fuel_sim.node_parameters import declare_params
from c130_fuel_sim.parameters import ParameterError

from . import registry
from .controller import trial_seed


class ControllerNode(ContractNode):
    def __init__(self, kind: str, **kwargs):
        super().__init__(kind, **kwargs)
        self.kind = kind
        self.table = registry.parameters(kind)
        declare_params(self, self.table)
        self.controller = self._build(self._values())
        self.add_on_set_parameters_callback(self._check_combination)
        self.trial: protocol.StartedTrial | None = None
        self.trial_end_ns: int | None = None  # the stamp of the current trial's end
        self.refused = ""  # why this controller will not act in the current trial
        self.built = False  # the controller for the current trial
        # the newest scenario's diagnoses (decided step, scenario), in the order they came
        self.diagnoses: dict[int, list[tuple[int | None, model.Scenario]]] = {}
        self.waiting: JointState | None = None
        self.logged: set[str] = set()  # the controller's notes already logged
        self.last_answered_ns = -1
        self.resets = 0

        self.matches = {"command_matches": 0, "decision_matches": 0}  # ever, per writer
        self.command_pub = self.create_publisher(
            JointState, protocol.VALVE_CMD, contract.STREAM_QOS,
            event_callbacks=self._links_callbacks("command_matches"))
        self.decision_pub = self.create_publisher(
            JointState, protocol.DECISIONS, contract.STREAM_QOS,
            event_callbacks=self._links_callbacks("decision_matches"))
        self.status_pub = self.create_publisher(DiagnosticArray, protocol.DIAGNOSTICS,
                                                contract.STREAM_QOS,
                                                event_callbacks=self._links_callbacks())
        self.create_subscription(JointState, self.get_parameter("measurement_topic").value,
                                 self._on_levels, contract.NEWEST_QOS)
        # every diagnosis, not the newest only: a diagnoser speaks after each measurement,
        # and the one a step acts on is its verdict on the step before (or on the step
        # itself, with diagnosis_wait)
        self.create_subscription(DiagnosticArray, protocol.DIAGNOSIS, self._on_diagnosis,
                                 contract.STREAM_QOS)
        self.create_subscription(DiagnosticArray, protocol.TRIAL_EVENTS, self._on_event,
                                 contract.STREAM_QOS)
        self.create_service(Trigger, "~/reset", self._on_reset)

    # --- links -------------------------------------------------------------------------
    def _links_callbacks(self, counter: str = "") -> PublisherEventCallbacks:
        def matched(info) -> None:
            if counter:
                self.matches[counter] = info.total_count
            self._report_links()
        return PublisherEventCallbacks(matched=matched)

    def _report_links(self) -> None:
        """The readers our writers have matched, on /diagnostics whenever one changes. The
        plant's and the recorder's command and decision readers are volatile: a command
        sent before our writer has matched them is lost, and a reader's match (which a
        graph sees) can come before the writer's. A graph waits for this before a trial:
        the matches each writer has ever made (a reader that replaces a dead one adds one,
        even while DDS still counts the dead one), and the readers matched now."""
        self.status_pub.publish(contract.status_array(
            0, protocol.CONTROLLER_STATUS, "links",
            {"node": self.get_name(), "pid": os.getpid(),
             "command_readers": self.command_pub.get_subscription_count(),
             "decision_readers": self.decision_pub.get_subscription_count(),
             **self.matches}))

    # --- parameters --------------------------------------------------------------------
    def _values(self, changes=()) -> dict:
        values = {p.name: self.get_parameter(p.name).value for p in self.table}
        values.update({p.name: p.value for p in changes})
        return values

    def _build(self, values):
        try:
            return registry.spec(self.kind).build(values)
        except ValueError as err:  # a combination no single range can refuse
            raise ParameterError(f"parameters {err}") from None

    def _check_combination(self, parameters) -> SetParametersResult:
        try:
            self._build(self._values(parameters))
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    # --- trials ------------------------------------------------------------------------
    def _start(self, trial: protocol.StartedTrial) -> None:
        """A new trial. Its controller (the current parameters, the initial state, a seed
        of its own) is built for its first measurement: a restarted controller learns of
        every trial still in the events' history, and learning for each would be wasted."""
        self.trial, self.built, self.trial_end_ns, self.refused = trial, False, None, ""
        dt = self.get_parameter("dt").value
        period = self.get_parameter("control_period").value or dt
        if dt != trial.dt:  # its model would predict another plant: no answer is right
            self._refuse(f"the controller's dt {dt} differs from the plant's dt {trial.dt}; "
                         "set dt for both")
        elif period != trial.control_period:
            self._refuse(f"the controller's control_period {period} differs from the "
                         f"plant's {trial.control_period}; set control_period for both")

    def _refuse(self, why: str) -> None:
        """Say once, on /diagnostics, why no step of the current trial will be answered."""
        trial, self.refused = self.trial, why
        self.get_logger().error(f"refusing trial {trial.number}: {why}")
        self.status_pub.publish(contract.ros_message(protocol.controller_refusal(
            trial.number, trial.run, self.get_name(), why)))

    def _reset_controller(self, seed) -> None:
        self.controller = self._build(self._values())
        self.controller.reset(seed)

    def _told(self, step: int) -> model.Scenario | None:
        """The diagnosis the current trial's ``step`` acts on (None: still to come)."""
        return protocol.applicable(self.diagnoses.get(self.trial.scenario_id, []), step,
                                   self.get_parameter("diagnosis_wait").value)

    def _on_event(self, msg: DiagnosticArray) -> None:
        values = protocol.find_status(msg, protocol.TRIAL_STATUS)
        if values is None:
            return
        stamp_ns = protocol.stamp_ns(msg.header.stamp)
        if self.trial is not None and stamp_ns < self.trial.start_ns:
            return  # an earlier trial's (a restarted controller gets the history too)
        if values[""] == protocol.TRIAL_STARTED:
            self._start(protocol.StartedTrial.of_event(values, stamp_ns))
        elif self.trial is not None and int(values["trial"]) == self.trial.number:
            self.trial_end_ns = stamp_ns
        self._retry_waiting()

    def _on_diagnosis(self, msg: DiagnosticArray) -> None:
        try:
            told, scenario_id = protocol.parse_diagnosis(msg)
            decided = protocol.decided_step(protocol.find_status(msg, protocol.DIAGNOSIS_STATUS))
        except ValueError as err:
            self.get_logger().warning(f"ignored a malformed diagnosis: {err}")
            return
        protocol.add_diagnosis(self.diagnoses, scenario_id, decided, told)
        self._retry_waiting()

    def _on_reset(self, request, response):
        """The initial state again, seeded apart from any trial's seed."""
        self.resets += 1
        plant_seed = self.trial.seed if self.trial is not None else 0
        self._reset_controller(trial_seed(self.get_parameter("seed").value, plant_seed)
                               + [self.resets])
        response.success, response.message = True, f"{self.kind} reset ({self.resets})"
        return response

    # --- measurements ------------------------------------------------------------------
    def _retry_waiting(self) -> None:
        if self.waiting is not None:
            msg, self.waiting = self.waiting, None
            self._on_levels(msg)

    def _on_levels(self, msg: JointState) -> None:
        stamp_ns = protocol.stamp_ns(msg.header.stamp)
        if stamp_ns <= self.last_answered_ns:
            return
        trial, named = self.trial, protocol.trial_of(msg)
        if named is None:
            self.get_logger().warning("ignored a measurement that names no trial")
            return
        if trial is not None and stamp_ns < trial.start_ns:
            return  # an earlier trial's (stamps only grow, over the plant's runs too)
        if trial is None or named != trial.named \
                or not protocol.is_of_start(msg, trial.start_ns) \
                or self._told(trial.step_index(stamp_ns)) is None:
            self.waiting = msg  # its trial (or the diagnosis it acts on) is still to come
            return
        if stamp_ns == self.trial_end_ns or self.refused:
            return  # this trial's final state, or a refused trial
        try:
            measured = protocol.read_channels(msg, model.TANKS)
        except ValueError as err:
            self.get_logger().warning(f"ignored a malformed measurement: {err}")
            return
        if not self.built:
            self._reset_controller(trial_seed(self.get_parameter("seed").value, trial.seed))
            self.built = True
            refusal = self.controller.refusal(self._told(trial.step_index(stamp_ns)))
            if refusal:
                self._refuse(refusal)
                return
        told = self._told(trial.step_index(stamp_ns))
        if told != self.controller.diagnosis:
            self.controller.diagnose(told)
        started = time.perf_counter()
        decision = self.controller.act(measured, trial.step_index(stamp_ns))
        elapsed_ms = (time.perf_counter() - started) * 1e3
        for note in sorted(self.controller.notes - self.logged):
            self.get_logger().warning(f"trial {trial.number}: {note}")
        self.logged |= self.controller.notes
        self.last_answered_ns = stamp_ns
        self.command_pub.publish(cdr.encode_channels(stamp_ns, fuel_system.VALVES,
                                                     decision.valves, self.kind))
        self.decision_pub.publish(cdr.encode_channels(
            stamp_ns, protocol.DECISION_CHANNELS,
            [decision.action, elapsed_ms, decision.model_evaluations], self.kind))


def about(kind: str) -> str:
    """What the ``kind`` node does, for its ``--help``."""
    what = registry.spec(kind).summary
    return (f"The {kind} controller node. {what[:1].upper() + what[1:] + '. ' if what else ''}"
            "It answers each measurement on /fuel/levels with a valve command on "
            "/fuel/valve_cmd and reports the decision's cost on /controller/decisions.")


def _run(kind: str, args) -> None:
    run_node(lambda: ControllerNode(kind), kind, args, about=about(kind),
             table=registry.parameters(kind))


def _main(kind: str):
    def main(args=None):
        _run(kind, args)
    return main


def main(args=None):
    """``ros2 run c130_ftc_controllers controller NAME [--ros-args ...]``: any controller by
    name, a plugin's included; the node is called NAME, so its params file is keyed NAME."""
    import sys
    import textwrap

    from rclpy.utilities import remove_ros_args
    names = remove_ros_args(sys.argv if args is None else args)[1:]
    if names in (["-h"], ["--help"]):
        print("usage: ros2 run c130_ftc_controllers controller NAME [--ros-args ...]\n\n"
              + textwrap.fill("Run any controller by name as a node, a plugin's included: "
                              f"NAME is one of {', '.join(sorted(registry.controllers()))}. "
                              "The node is called NAME, so its params file is keyed NAME; "
                              "'controller NAME --help' lists its parameters.", 88))
        sys.exit(0)
    names = [name for name in names if name not in ("-h", "--help")]
    if len(names) != 1:
        print("usage: ros2 run c130_ftc_controllers controller NAME [--ros-args ...]; NAME "
              f"is one of {', '.join(sorted(registry.controllers()))}", file=sys.stderr)
        sys.exit(2)
    try:
        registry.spec(names[0])
    except registry.UnknownController as err:
        print(f"[controller] {err}", file=sys.stderr)
        sys.exit(2)
    _run(names[0], args)


main_mpc = _main("mpc")
main_offline_rl = _main("offline_rl")
main_online_rl = _main("online_rl")
main_none = _main("none")
main_all_open = _main("all_open")
main_random = _main("random")
main_neural_rl = _main("neural_rl")
