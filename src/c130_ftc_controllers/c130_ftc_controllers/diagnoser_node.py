"""The diagnoser node: it finds each trial's fault in the measurements and announces it
on /fuel/diagnosis, as the fault injector's oracle would
(``ros2 run c130_ftc_controllers diagnoser``).

It finds each trial's fault scenario in the data (``diagnoser.py``) and says so on
/fuel/diagnosis in the form the fault injector's announcement has, so no controller
changes: after each measurement, with the step it decided at (``decided_step``), its
confidence and its candidates. It reads the measurements (/fuel/levels, or the topic its
``measurement_topic`` names), the valves the plant applied in each substep (/fuel/valves,
stamped at the substep's end: what /fuel/valve_cmd commanded, from when it applied, held
where a command was missed) and /trial/events (each trial's start, dt, control period and
scenario id). It knows the
nominal model and the sensor noise, not the fault. At a trial's start it says "none"
(decided step -1), so the trial's first step has a diagnosis to act on.
"""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray

from c130_fuel_sim import contract, helptext, protocol
from c130_fuel_sim.node_main import run_node

from .diagnoser import DIAGNOSER, Diagnoser, DiagnoserConfig, Diagnosis, found_fields
from .step_follower_node import StepFollowerNode


class DiagnoserNode(StepFollowerNode):
    def __init__(self, **kwargs):
        super().__init__("diagnoser", DIAGNOSER, **kwargs)
        self.core: Diagnoser | None = None
        # every verdict is kept for late joiners and the recorder (not the newest only)
        self.diagnosis_pub = self.create_publisher(DiagnosticArray, protocol.DIAGNOSIS,
                                                   contract.STREAM_QOS)
        self._follow(self.get_parameter("measurement_topic").value)

    def _publish(self, told: Diagnosis, stamp) -> None:
        self.diagnosis_pub.publish(contract.diagnosis_msg(
            protocol.stamp_ns(stamp), told.scenario, self.steps.trial.scenario_id,
            found_fields(told)))

    def _trial_started(self, stamp) -> None:
        values = {p.name: self.get_parameter(p.name).value for p in DIAGNOSER}
        self.core = Diagnoser(DiagnoserConfig.from_values(values, self.steps.trial.dt))
        self._publish(self.core.told, stamp)

    def _advance(self) -> None:
        if self.core is None:
            return
        for ready in self.steps.ready():
            if self.core.step_index is None and ready.step != 0:
                # a trial it joined late (an earlier one, from the plant's history, whose
                # first states that history no longer holds): nothing to diagnose
                self.core = None
                return
            self._publish(self.core.observe(ready.measured, ready.valves, ready.step),
                          ready.msg.header.stamp)


def main(args=None):
    run_node(DiagnoserNode, "diagnoser", args, about=helptext.summary(__doc__),
             table=DIAGNOSER)
