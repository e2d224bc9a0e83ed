"""The live node: the contract's topics, as DDS delivers them (serialized, untouched), to
a Foxglove WebSocket server and a page in the browser (``live_view``).

    ros2 run c130_bringup live [--ros-args -p port:=8765 -p http_port:=8080 -p topics:=[...]]

A topic is read only while a client watches it (as foxglove_bridge does): a live node that
nobody looks at reads the trial events and the announcements alone, which a late joiner
is sent again. Its readers take messages in batches (it sleeps ``BATCH_EVERY`` after
taking what was queued) and hand each to the SDK, which queues it per client and never
blocks: a slow or stalled client costs the graph nothing but the reading
(bench/live_view.py measures it), and the node takes only the CPU nobody else wants
(``priority``), so under load it is the view that falls behind. The streams are read best effort, volatile,
keep last ``READER_DEPTH``: a reader that joins late asks the plant for no history, and
one that falls behind drops its oldest. The events and announcements are read transient local, so
a live node started mid-trial knows the trial. Its status on /diagnostics (``live``:
clients, subscriptions, the topics it reads, the URLs) changes as clients come and go.
"""
from __future__ import annotations

import os

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile

from c130_bringup.live.server import KEPT_TOPICS, PARAMETERS, LiveView
from c130_fuel_sim import contract, helptext, protocol
from c130_fuel_sim.contract_node import ContractNode
from c130_fuel_sim.node_main import run_node
from c130_fuel_sim.node_parameters import declare_params

#: Seconds the node sleeps after taking what was queued: it wakes once for several
#: lockstep steps (a screen shows 60 frames a second at most).
BATCH_EVERY = 0.01
READER_DEPTH = 100
LIVE_STATUS = "live"


def reader_qos(topic: str) -> QoSProfile:
    """Reliable and transient local for what a late joiner is told (only our nodes write
    those); best effort and volatile for the rest, the open topics included (any
    publisher matches): a view that falls behind drops, and the writers keep no account
    of what it acknowledged (the plant's writers did, for every sample, when it was
    reliable)."""
    if topic in KEPT_TOPICS:
        return contract.qos(10)
    return contract.qos(READER_DEPTH, durable=False, reliable=False)


#: What the ``priority`` parameter does to every thread of the process.
LOW_NICE = 10


def lower_priority(priority: str) -> None:
    """Every thread of the process at ``priority``: ``idle`` is Linux's SCHED_IDLE (the CPU
    only when nothing else wants it), ``low`` nice 10, ``normal`` unchanged. Linux keeps
    these per thread: the middleware's threads, which take the messages, and the SDK's
    are all running by now; a thread started later inherits its starter's."""
    if priority == "normal" or not os.path.isdir("/proc/self/task"):
        return
    for task in os.listdir("/proc/self/task"):
        try:
            if priority == "idle":
                os.sched_setscheduler(int(task), os.SCHED_IDLE, os.sched_param(0))
            else:
                os.setpriority(os.PRIO_PROCESS, int(task), LOW_NICE)
        except OSError:  # a thread that has just ended
            pass


class LiveNode(ContractNode):
    def __init__(self, **kwargs):
        super().__init__("live", **kwargs)
        values = declare_params(self, PARAMETERS)
        self.topics = list(dict.fromkeys(values["topics"]))
        self.readers = {}
        self.wanted_changed = False
        self.changed = self.create_guard_condition(self._on_change)
        self.view = LiveView({topic: protocol.TOPIC_TYPES[topic]
                              for topic in self.topics},
                             values["address"], values["port"], values["http_port"],
                             values["backlog"], values["limit_beam"], on_change=self._changed)
        self.urls = self.view.urls(values["address"])
        self.status_pub = self.create_publisher(DiagnosticArray, protocol.DIAGNOSTICS,
                                                contract.STREAM_QOS)
        self._read_what_is_wanted()
        # Up (at full speed, so that it comes up under load too), it yields the cores to
        # the graph it watches.
        lower_priority(values["priority"])
        self.get_logger().info(f"Foxglove WebSocket on {self.urls[0]} (subprotocol "
                               f"foxglove.sdk.v1), the page on {self.urls[1]}")
        self._publish_status()

    def _changed(self, wanted_changed: bool) -> None:
        """From the SDK's threads: the spin does the rest (subscriptions are the node's)."""
        self.wanted_changed |= wanted_changed
        self.changed.trigger()

    def _on_change(self) -> None:
        if self.wanted_changed:
            self.wanted_changed = False
            self._read_what_is_wanted()
        self._publish_status()

    def _read_what_is_wanted(self) -> None:
        """A reader for each topic the view wants, none for the others."""
        wanted = self.view.wanted()
        for topic in [t for t in self.readers if t not in wanted]:
            self.destroy_subscription(self.readers.pop(topic))
        for topic in [t for t in self.topics if t in wanted and t not in self.readers]:
            self.readers[topic] = self.create_subscription(
                contract.TOPICS[topic][0], topic, self._forward(topic), reader_qos(topic),
                raw=True, qos_overriding_options=None)  # readers come and go: no overrides

    def _forward(self, topic: str):
        put = self.view.put
        return lambda data: put(topic, data)

    def _publish_status(self) -> None:
        self.status_pub.publish(contract.status_array(
            0, LIVE_STATUS, "serving",
            {**self.view.status(), "reading": " ".join(sorted(self.readers)),
             "websocket": self.urls[0], "page": self.urls[1]}))

    def destroy_node(self):
        self.view.close()
        return super().destroy_node()


def main(args=None):
    run_node(LiveNode, "live", args, batch_every=BATCH_EVERY, about=helptext.summary(__doc__),
             table=PARAMETERS)
