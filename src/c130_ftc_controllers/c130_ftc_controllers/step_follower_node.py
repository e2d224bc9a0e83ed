"""What the nodes that work step by step on the plant's output (the estimator, the
diagnoser, the prognoser) share: they follow the plant's trials from its topics
(``TrialSteps`` pairs each measurement with the valves of the substeps that led to it),
count and log malformed input instead of dying on it, and work whenever a step may have
become ready (``_advance``); those that act on a diagnosis (the estimator, the prognoser)
follow /fuel/diagnosis too (``_follow_diagnosis``, ``_told``).
"""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from c130_fuel_sim import contract, model, protocol
from c130_fuel_sim.contract_node import ContractNode
from c130_fuel_sim.node_parameters import declare_params

from .trial_steps import AFTER, TrialSteps


class StepFollowerNode(ContractNode):
    def __init__(self, name: str, table, **kwargs):
        """Declares ``table`` (and ``after_ns``, which a node replacing one that died is
        started with); ``_follow`` then subscribes, once the node knows its topics."""
        super().__init__(name, **kwargs)
        self.steps = TrialSteps(declare_params(self, table + (AFTER,))["after_ns"])
        self.rejected = 0

    def _follow(self, measurement_topic: str) -> None:
        self.create_subscription(JointState, measurement_topic, self._on_levels,
                                 contract.COMPLETE_QOS)
        self.create_subscription(JointState, protocol.VALVES, self._on_valves,
                                 contract.COMPLETE_QOS)
        self.create_subscription(DiagnosticArray, protocol.TRIAL_EVENTS, self._on_event,
                                 contract.STREAM_QOS)

    def _follow_diagnosis(self) -> None:
        # the newest scenario's diagnoses (decided step, scenario), in the order they came
        self.diagnoses: dict[int, list[tuple[int | None, model.Scenario]]] = {}
        self.create_subscription(DiagnosticArray, protocol.DIAGNOSIS, self._on_diagnosis,
                                 contract.STREAM_QOS)

    def _on_diagnosis(self, msg: DiagnosticArray) -> None:
        try:
            told, scenario_id = protocol.parse_diagnosis(msg)
            decided = protocol.decided_step(protocol.find_status(msg, protocol.DIAGNOSIS_STATUS))
        except ValueError as err:
            self._reject("diagnosis", err)
            return
        protocol.add_diagnosis(self.diagnoses, scenario_id, decided, told)
        self._advance()

    def _told(self, step: int) -> model.Scenario | None:
        """The diagnosis step ``step`` of the current trial goes by (None: none yet)."""
        trial = self.steps.trial
        return protocol.applicable(self.diagnoses.get(trial.scenario_id, []), step,
                                   self.get_parameter("diagnosis_wait").value)

    def _reject(self, what: str, err: Exception) -> None:
        self.rejected += 1
        self.get_logger().warning(f"ignored a malformed {what} ({self.rejected} so far): {err}")

    def _on_event(self, msg: DiagnosticArray) -> None:
        values = protocol.find_status(msg, protocol.TRIAL_STATUS)
        if values is None or values[""] != protocol.TRIAL_STARTED:
            return
        if self.steps.start(values, protocol.stamp_ns(msg.header.stamp)):
            self._trial_started(msg.header.stamp)
            self._advance()

    def _on_levels(self, msg: JointState) -> None:
        try:
            self.steps.add_measurement(msg)
        except ValueError as err:
            self._reject("measurement", err)
            return
        self._advance()

    def _on_valves(self, msg: JointState) -> None:
        try:
            self.steps.add_valves(msg)
        except ValueError as err:
            self._reject("valve state", err)
            return
        self._advance()

    def _trial_started(self, stamp) -> None:
        """A new trial is followed (``self.steps.trial``), stamped ``stamp``."""
        raise NotImplementedError

    def _advance(self) -> None:
        """Work on every step of the current trial that is ready."""
        raise NotImplementedError
