"""The fault-injection node: decides each trial's fault scenario and tells the plant and,
as a diagnoser would, the controllers.

The paper assumes a correct and timely diagnosis, so by default the diagnosis names the
true scenario from its onset; with ``announce_diagnosis`` false it says nothing, and a
diagnoser node has to find the fault. Both announcements are latched (TRANSIENT_LOCAL) and carry
the trial step each fault applies from, so the plant and controllers act on them at the
same step whatever the DDS delivery delay: lockstep runs stay deterministic.
"""
from __future__ import annotations

import array

from diagnostic_msgs.msg import DiagnosticArray
from std_srvs.srv import Trigger

from . import contract, faults, helptext, parameters, protocol
from .contract_node import ContractNode
from .node_main import run_node
from .node_parameters import declare_params
from .scenarios import FaultDraw, diagnosed

PARAMETERS = parameters.FAULT_INJECTOR


class FaultInjectorNode(ContractNode):
    def __init__(self, **kwargs):
        super().__init__("fault_injector", **kwargs)
        declare_params(self, PARAMETERS)
        # the announcements' writers keep a history (protocol.ANNOUNCEMENT_DEPTH)
        self.leak_pub = self.create_publisher(DiagnosticArray, protocol.LEAK,
                                              contract.TOPICS[protocol.LEAK][1])
        self.diagnosis_pub = self.create_publisher(DiagnosticArray, protocol.DIAGNOSIS,
                                                   contract.TOPICS[protocol.DIAGNOSIS][1])
        self.create_service(Trigger, "~/next_scenario", self._on_next_scenario)
        self.scenario_id = self._param("first_scenario_id") - 1
        self.fault_draw = self._new_draw()
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.announce()

    def _param(self, name):
        value = self.get_parameter(name).value
        return list(value) if isinstance(value, array.array) else value  # a set array

    def _new_draw(self) -> FaultDraw:
        """The draws from the start, moved on to ``first_draw``."""
        draw = FaultDraw(self._param("draw"), self._param("fault"), self._param("faults"),
                         self._param("seed"))
        for _ in range(self._param("first_draw")):
            draw.next()
        return draw

    def announce(self) -> str:
        """Publish a new scenario (a new scenario_id) to the plant and the controllers."""
        self.scenario_id += 1
        truth = faults.parse(self.fault_draw.next(), self._param("leak_constant"),
                             self._param("onset_step"))
        stamp = self.get_clock().now().nanoseconds  # wall clock: announcements are not sim time
        self.leak_pub.publish(contract.leak_msg(stamp, truth, self.scenario_id))
        summary = f"scenario {self.scenario_id}: {truth}"
        if self._param("announce_diagnosis"):
            delay = self._param("detection_delay")
            told = diagnosed(truth, self._param("diagnosed_fault"))
            self.diagnosis_pub.publish(contract.diagnosis_msg(stamp, told.delayed(delay),
                                                              self.scenario_id))
            summary += f", diagnosed as {told}" if told != truth else ""
        self.get_logger().info(summary)
        return summary

    def _on_parameters_set(self, parameters) -> None:
        if any(p.name in ("seed", "draw", "faults", "fault", "first_draw")
               for p in parameters):
            self.fault_draw = self._new_draw()  # the draws start afresh
        for parameter in parameters:
            if parameter.name == "first_scenario_id":  # ids only grow
                self.scenario_id = max(self.scenario_id, parameter.value - 1)
        self.announce()

    def _on_next_scenario(self, request, response):
        response.message = self.announce()
        response.success = True
        return response


def main(args=None):
    run_node(FaultInjectorNode, "fault_injector", args, about=helptext.summary(__doc__),
             table=PARAMETERS)
