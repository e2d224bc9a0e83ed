"""The prognoser node: at every measurement, the trial's predicted end time, the fuel
stranded then and the first failure-threshold crossing, each with its spread, on
/fuel/prognosis (``ros2 run c130_ftc_controllers prognoser``).

It follows the plant's trials as the controller does (``prognoser.py``): the levels the
running controller is shown (/fuel/levels, or the topic its ``measurement_topic`` names),
the valves the plant stepped with (/fuel/valves), each trial's start (/trial/events: its
seed and the plant's time) and the diagnosis the controller acts on (/fuel/diagnosis, the
oracle's or a diagnoser's verdict on the step before). Its prediction of step k is
stamped and framed like the measurement of step k; a measurement waits until all of that
has arrived, so topics arriving in any order give the prognoses the in-process harness
gives. No controller reads /fuel/prognosis.
"""
from __future__ import annotations

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import JointState

from c130_fuel_sim import cdr, contract, helptext, model, protocol
from c130_fuel_sim.node_main import run_node
from c130_fuel_sim.parameters import ParameterError

from .prognoser import PROGNOSER, Prognoser, PrognoserConfig, Timing
from .step_follower_node import StepFollowerNode


class PrognoserNode(StepFollowerNode):
    def __init__(self, **kwargs):
        super().__init__("prognoser", PROGNOSER, **kwargs)
        PrognoserConfig.from_values(self._values())  # a twin that cannot be built: exit 2
        self.add_on_set_parameters_callback(self._check_twin)
        self.core: Prognoser | None = None
        self.joined_late = False  # the current trial began before this node saw it
        self.prognosis_pub = self.create_publisher(JointState, protocol.PROGNOSIS,
                                                   contract.STREAM_QOS)
        self._follow_diagnosis()
        self._follow(self.get_parameter("measurement_topic").value)

    def _values(self, changes=()) -> dict:
        values = {p.name: self.get_parameter(p.name).value for p in PROGNOSER}
        values.update({p.name: p.value for p in changes})
        return values

    def _check_twin(self, parameters) -> SetParametersResult:
        try:
            PrognoserConfig.from_values(self._values(parameters))
        except (ParameterError, ValueError) as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _trial_started(self, stamp) -> None:
        self.core, self.joined_late = None, False  # built at its first measurement

    def _advance(self) -> None:
        """Predict from every measurement of the current trial whose inputs have all
        arrived, in step order."""
        trial = self.steps.trial
        if trial is None:
            return
        for ready in self.steps.ready(lambda step: self._told(step) is not None):
            if self.joined_late:
                continue
            if self.core is None:
                if ready.step != 0:
                    # a trial it joined late (the plant's history no longer holds its
                    # first states): its twin cannot be the running controller
                    self.joined_late = True
                    self.get_logger().warning(
                        f"trial {trial.number} joined at step {ready.step}: its first "
                        "states are gone from the plant's history, so none of it is "
                        "predicted")
                    continue
                self.core = Prognoser(PrognoserConfig.from_values(self._values()))
                self.core.start(Timing(trial.dt, trial.control_period, trial.command_delay),
                                trial.seed)
            # the valves of the substep that reached it (none before the first)
            held = ready.valves[-1] if len(ready.valves) else np.zeros(model.N_TANKS)
            msg = ready.msg
            prognosis = self.core.observe(ready.measured, held, ready.step,
                                          trial.time_of(protocol.stamp_ns(msg.header.stamp)),
                                          self._told(ready.step))
            if prognosis is not None:
                self.prognosis_pub.publish(cdr.encode_channels(
                    protocol.stamp_ns(msg.header.stamp), protocol.PROGNOSIS_CHANNELS,
                    prognosis.channels(), msg.header.frame_id))


def main(args=None):
    run_node(PrognoserNode, "prognoser", args, about=helptext.summary(__doc__),
             table=PROGNOSER)
