"""The state estimator node: an extended Kalman filter on the plant's model that
answers each measurement with its estimate of the levels
(``ros2 run c130_ftc_controllers estimator``).

It answers each measurement on /fuel/levels with the filter's estimate on
/fuel/estimated_levels, with the measurement's stamp, trial frame and channels, so a
controller started with ``measurement_topic:=/fuel/estimated_levels`` needs nothing else.
The estimate of step k needs the valves the plant applied in each substep since the
measurement before (/fuel/valves, which the plant stamps at each substep's end: those
stamped after that measurement, up to this one's stamp), the trial's start (its dt and
control period, from the plant) and the diagnosis it goes by (the oracle's, or a
diagnoser's verdict on step k - 1); a measurement waits until all have arrived, so topics
arriving in any order give the estimates the in-process harness gives.
"""
from __future__ import annotations

from sensor_msgs.msg import JointState

from c130_fuel_sim import cdr, contract, fuel_system, helptext, protocol
from c130_fuel_sim.node_main import run_node

from .estimator import ESTIMATOR, EstimatorConfig, LevelEstimator
from .step_follower_node import StepFollowerNode


class EstimatorNode(StepFollowerNode):
    def __init__(self, **kwargs):
        super().__init__("estimator", ESTIMATOR, **kwargs)
        self.filter: LevelEstimator | None = None
        self.estimate_pub = self.create_publisher(JointState, protocol.ESTIMATED_LEVELS,
                                                  contract.STREAM_QOS)
        self._follow_diagnosis()
        self._follow(protocol.LEVELS)

    def _trial_started(self, stamp) -> None:
        self.filter = None  # built when the trial's diagnosis is known

    def _advance(self) -> None:
        """Estimate every measurement of the current trial whose inputs have all arrived,
        in stamp order, each under the diagnosis it goes by."""
        trial = self.steps.trial
        if trial is None:
            return
        for ready in self.steps.ready(lambda step: self._told(step) is not None):
            told = self._told(ready.step)
            if self.filter is None:
                self.filter = LevelEstimator(EstimatorConfig.from_values(
                    {p.name: self.get_parameter(p.name).value for p in ESTIMATOR}, trial.dt))
                self.filter.diagnose(told)
            elif told != self.filter.diagnosis:
                self.filter.diagnose(told)  # told mid-trial: it filters the trial again
            estimate = self.filter.estimate(ready.measured, ready.valves, ready.step)
            self.estimate_pub.publish(cdr.encode_channels(
                protocol.stamp_ns(ready.msg.header.stamp), fuel_system.TANKS, estimate,
                ready.msg.header.frame_id))


def main(args=None):
    run_node(EstimatorNode, "estimator", args, about=helptext.summary(__doc__),
             table=ESTIMATOR)
