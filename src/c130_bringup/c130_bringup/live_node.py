"""The live node: the contract's topics, as DDS delivers them (serialized, untouched), to
a Foxglove WebSocket server and a page in the browser (``live_view``).

    ros2 run c130_bringup live [--ros-args -p port:=8765 -p http_port:=8080 -p topics:=[...]]

Its readers take messages in batches (it sleeps ``BATCH_EVERY`` after taking what was
queued) and hand each to the SDK, which queues it per client and never blocks: a slow or
stalled client costs the graph nothing (bench/live_view.py measures it). The streams are
read volatile, keep last ``READER_DEPTH``: a reader that joins late asks the plant for no
history, and one that falls behind drops its oldest. The events and announcements are read
transient local, so a live node started mid-trial knows the trial. Its status on
/diagnostics (``live``: clients, subscriptions, the URLs) changes as clients come and go.
"""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from c130_fuel_sim import contract
from c130_fuel_sim.node_support import ContractNode, declare_params, run_node

from .live_view import PARAMETERS, LiveView
from .recorder_node import type_name

#: Seconds the node sleeps after taking what was queued: it wakes once for several
#: lockstep steps (a screen shows 60 frames a second at most).
BATCH_EVERY = 0.01
READER_DEPTH = 100
LIVE_STATUS = "live"
#: What a late joiner must be told: read transient local (only our nodes write them).
KEPT_TOPICS = (contract.TRIAL_EVENTS, contract.LEAK, contract.DIAGNOSIS)


def reader_qos(topic: str) -> QoSProfile:
    durable = topic in KEPT_TOPICS
    return QoSProfile(depth=10 if durable else READER_DEPTH, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if durable
                      else DurabilityPolicy.VOLATILE)


class LiveNode(ContractNode):
    def __init__(self, **kwargs):
        super().__init__("live", **kwargs)
        values = declare_params(self, PARAMETERS)
        topics = list(dict.fromkeys(values["topics"]))
        self.changed = self.create_guard_condition(self._publish_status)
        self.view = LiveView({topic: type_name(contract.TOPICS[topic][0]) for topic in topics},
                             values["address"], values["port"], values["http_port"],
                             values["backlog"], values["limit_beam"],
                             on_change=lambda: self.changed.trigger())
        self.urls = self.view.urls(values["address"])
        self.status_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS,
                                                contract.EVENT_QOS)
        for topic in topics:
            self.create_subscription(contract.TOPICS[topic][0], topic, self._forward(topic),
                                     reader_qos(topic), raw=True)
        self.get_logger().info(f"Foxglove WebSocket on {self.urls[0]} (subprotocol "
                               f"foxglove.sdk.v1), the page on {self.urls[1]}")
        self._publish_status()

    def _forward(self, topic: str):
        put = self.view.put
        return lambda data: put(topic, data)

    def _publish_status(self) -> None:
        self.status_pub.publish(contract.status_array(
            contract.sim_time(0, 1.0), LIVE_STATUS, "serving",
            {**self.view.status(), "websocket": self.urls[0], "page": self.urls[1]}))

    def destroy_node(self):
        self.view.close()
        return super().destroy_node()


def main(args=None):
    run_node(LiveNode, "live", args, batch_every=BATCH_EVERY)
