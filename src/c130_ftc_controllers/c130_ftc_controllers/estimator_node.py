"""The state estimator node: ``ros2 run c130_ftc_controllers estimator``.

It answers each measurement on /fuel/levels with the filter's estimate on
/fuel/estimated_levels, with the measurement's stamp, trial frame and channels, so a
controller started with ``measurement_topic:=/fuel/estimated_levels`` needs nothing else.
The estimate of step k needs the valves the plant applied in the step that led to it
(/fuel/valves, stamped like the measurement), the trial's start (its dt, from the plant)
and its scenario's diagnosis; a measurement waits until all three have arrived, so topics
arriving in any order give the estimates the in-process harness gives.
"""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from c130_fuel_sim import contract, model
from c130_fuel_sim.node_support import ContractNode, declare_params, run_node

from .estimator import ESTIMATOR, EstimatorConfig, LevelEstimator


class EstimatorNode(ContractNode):
    def __init__(self, **kwargs):
        super().__init__("estimator", **kwargs)
        declare_params(self, ESTIMATOR)
        self.filter: LevelEstimator | None = None
        self.trial: tuple[int, int, float, int] | None = None
        """((run, number), start stamp ns, dt, scenario_id) of the newest trial started."""
        self.diagnoses: dict[int, model.Scenario] = {}
        self.measurements: dict[int, JointState] = {}  # by stamp, waiting for their turn
        self.valves: dict[int, list[float]] = {}
        self.last_ns = -1
        self.rejected = 0
        self.estimate_pub = self.create_publisher(JointState, contract.ESTIMATED_LEVELS,
                                                  contract.STREAM_QOS)
        self.create_subscription(JointState, contract.LEVELS, self._on_levels,
                                 contract.COMPLETE_QOS)
        self.create_subscription(JointState, contract.VALVES, self._on_valves,
                                 contract.COMPLETE_QOS)
        self.create_subscription(DiagnosticArray, contract.DIAGNOSIS, self._on_diagnosis,
                                 contract.LATCHED_QOS)
        self.create_subscription(DiagnosticArray, contract.TRIAL_EVENTS, self._on_event,
                                 contract.EVENT_QOS)

    def _reject(self, what: str, err: Exception) -> None:
        self.rejected += 1
        self.get_logger().warning(f"ignored a malformed {what} ({self.rejected} so far): {err}")

    def _on_event(self, msg: DiagnosticArray) -> None:
        values = contract.find_status(msg, contract.TRIAL_STATUS)
        if values is None or values[""] != contract.TRIAL_STARTED:
            return
        named, start_ns = (values.get("run", ""), int(values["trial"])), \
            contract.stamp_ns(msg.header.stamp)
        if self.trial is not None and start_ns <= self.trial[1]:
            return  # trials are ordered by stamp: numbers start again with each run
        self.trial = (named, start_ns, float(values["dt"]), int(values["scenario_id"]))
        self.filter = None  # built when the trial's diagnosis is known
        self._advance()

    def _on_diagnosis(self, msg: DiagnosticArray) -> None:
        try:
            told, scenario_id = contract.parse_diagnosis(msg)
        except ValueError as err:
            self._reject("diagnosis", err)
            return
        self.diagnoses = {scenario_id: told}
        self._advance()

    def _on_levels(self, msg: JointState) -> None:
        if contract.trial_of(msg) is None:
            self._reject("measurement", ValueError("it names no trial"))
            return
        self.measurements[contract.stamp_ns(msg.header.stamp)] = msg
        self._advance()

    def _on_valves(self, msg: JointState) -> None:
        try:
            valves = contract.read_channels(msg, model.VALVES)
        except ValueError as err:
            self._reject("valve state", err)
            return
        self.valves[contract.stamp_ns(msg.header.stamp)] = valves.tolist()
        self._advance()

    def _advance(self) -> None:
        """Estimate every measurement of the current trial whose inputs have all arrived,
        in stamp order."""
        if self.trial is None:
            return
        named, start_ns, dt, scenario_id = self.trial
        if self.filter is None:
            if scenario_id not in self.diagnoses:
                return
            self.filter = LevelEstimator(EstimatorConfig.from_values(
                {p.name: self.get_parameter(p.name).value for p in ESTIMATOR}, dt))
            self.filter.diagnose(self.diagnoses[scenario_id])
        for stamp in sorted(self.measurements):
            msg = self.measurements[stamp]
            if stamp < start_ns or stamp <= self.last_ns:
                del self.measurements[stamp]  # an earlier trial's
                continue
            if contract.trial_of(msg) != named:
                break  # the next trial's: it waits for its start event
            if stamp not in self.valves:
                break
            del self.measurements[stamp]
            try:
                measured = contract.read_channels(msg, model.TANKS)
            except ValueError as err:
                self._reject("measurement", err)
                continue
            step = round((stamp - start_ns) / (dt * 1e9))
            estimate = self.filter.estimate(measured, self.valves.pop(stamp), step)
            self.last_ns = stamp
            self.estimate_pub.publish(contract.levels_msg(msg.header.stamp, estimate,
                                                          msg.header.frame_id))
        self.valves = {s: v for s, v in self.valves.items() if s > self.last_ns}


def main(args=None):
    run_node(EstimatorNode, "estimator", args)
