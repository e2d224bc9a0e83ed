"""The recorder node: every topic of the contract, as serialized (raw) CDR, into a
rosbag2-compatible bag directory (``metadata.yaml`` + one chunked, compressed ``.mcap``).

    ros2 run c130_bringup recorder --ros-args -p bag:=runs/my_bag

It reads with keep-all, transient-local subscriptions, so it loses nothing however far
behind it falls and still gets what was published just before it matched. The chunk in
progress is finished at every trial end: after a SIGKILL the file is readable up to the
last finished trial. SIGINT or SIGTERM first take what DDS has already delivered, then
finish the file (summary, index and the rosbag2 metadata record) and write the final
``metadata.yaml``.

Setting ``bag`` (with ``custom_data``, atomically) while it runs starts the next bag, as a
graph that serves one condition after another needs: what is stamped up to the last trial
end the recorder has seen still goes to the old bag (topics arrive in no fixed order, so a
late decision of that trial may still be on its way), which is finished once the new bag
has its first trial whole; everything else goes to the new bag.

A recorder that replaces a dead one (``continue_bag``) writes the dead one's bag on, in
its next file, and leaves out what is stamped up to ``after_ns``: what the writers'
histories give it again belongs to trials the bag holds already, or to the trial that
runs again because a node died.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import SubscriptionEventCallbacks

from c130_bringup.bags import rosbag2
from c130_bringup.bags.reader import Bag
from c130_bringup.bags.sink import STEP_STAMPED_TOPICS, BagSink
from c130_bringup.bags.writer import RECORDER, BagExists, BagWriter
from c130_fuel_sim import cdr, contract, helptext, protocol
from c130_fuel_sim.contract_node import ContractNode
from c130_fuel_sim.node_main import run_node
from c130_fuel_sim.node_parameters import declare_params
from c130_fuel_sim.parameters import ParameterError

PARAMETERS = RECORDER
#: Seconds the recorder sleeps after taking what was queued: it wakes once for a few
#: lockstep steps instead of for each message, and the CPU it saves is the two cores'
#: the plant and controller step on. Nothing waits on it within 5 ms.
BATCH_EVERY = 0.005
#: Seconds between looks at a trial end whose answers are still out: one that waited a
#: whole look (one to two of these) is written whole as it is.
ANSWERS_WAIT = 0.5


def _scenario_id(data: bytes) -> int:
    """The scenario id an announcement (/fuel/leak, /fuel/diagnosis) names (-1: none)."""
    status = cdr.decode_diagnostic_array(data).status
    values = protocol.key_values(status[0]) if status else {}
    return int(values.get("scenario_id", -1))


def _last_scenarios(directory) -> dict[str, int]:
    """The newest scenario id a bag's announcements name, by topic (each topic apart: the
    last chunk of a killed recorder may have lost one topic's newest and not the other's)."""
    newest: dict[str, int] = {}
    for raw in Bag(directory).raw_messages([protocol.LEAK, protocol.DIAGNOSIS]):
        newest[raw.topic] = max(newest.get(raw.topic, -1), _scenario_id(raw.data))
    return newest


def _custom_data(items) -> dict[str, str]:
    custom_data = {}
    for item in items:
        key, sep, value = item.partition("=")
        if item and not (sep and key):
            raise ParameterError(f"parameter 'custom_data' has {item!r}; each item must "
                                 "be key=value")
        if item:
            custom_data[key] = value
    return custom_data


class RecorderNode(ContractNode):
    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        values = declare_params(self, PARAMETERS)
        self.after_ns = values["after_ns"]
        self.sink = self._open(values["bag"], values["custom_data"], values["continue_bag"])
        # what the writers' histories give a replacement again of the announcements its
        # predecessor recorded (their stamps are wall-clock, not the trials' sim time)
        self.announced_up_to = _last_scenarios(self.sink.writer.directory) \
            if values["continue_bag"] else {}
        self.closing: tuple[BagSink, int] | None = None
        """The previous bag, with the last trial end stamp that still belongs to it."""
        self.flushed_ns = -1  # the stamp of the last trial end written whole
        self.add_on_set_parameters_callback(self._check_next_bag)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        # Readers of the open topics are volatile (any publisher matches), so they keep no
        # history for a late match: the recorder says how many matches each has made, and
        # a graph waits for its controller to be matched here before a trial starts.
        self.matched = {topic: 0 for topic in protocol.OPEN_TOPICS}
        self.status_pub = self.create_publisher(DiagnosticArray, protocol.DIAGNOSTICS,
                                                contract.STREAM_QOS)
        self.pending_ns: int | None = None  # a trial end waiting on its answers, last look
        self.create_timer(ANSWERS_WAIT, self._flush_overdue)
        for topic, (msg_type, _) in contract.TOPICS.items():
            events = SubscriptionEventCallbacks(matched=self._on_matched(topic)) \
                if topic in protocol.OPEN_TOPICS else None
            self.create_subscription(msg_type, topic, self._writer_for(topic),
                                     contract.complete_reader_qos(topic), raw=True,
                                     event_callbacks=events)

    def _open(self, bag: str, custom_data, continue_bag: bool = False) -> BagSink:
        if not bag:
            raise ParameterError("parameter 'bag' is ''; it must name the bag directory")
        try:
            return BagSink(BagWriter(bag, _custom_data(custom_data), self.get_parameter(
                "compression").value, self.get_parameter("chunk_size").value,
                library="c130_bringup recorder", continue_bag=continue_bag), self._offered)
        except BagExists:
            raise ParameterError(f"parameter 'bag' is {bag!r}; a bag is already there") \
                from None
        except FileNotFoundError:
            raise ParameterError(f"parameter 'bag' is {bag!r}; with continue_bag it must "
                                 "hold a bag") from None

    # --- the next bag ------------------------------------------------------------------
    def _check_next_bag(self, parameters) -> SetParametersResult:
        """Refuse, before anything changes, a next bag that could not be opened."""
        changed = {p.name: p.value for p in parameters}
        try:
            if "custom_data" in changed:
                _custom_data(changed["custom_data"])
            if "bag" in changed:
                if not changed["bag"]:
                    raise ParameterError("parameter 'bag' is ''; it must name the bag "
                                         "directory")
                if Path(changed["bag"]).resolve() == self.sink.writer.directory.resolve() or \
                        BagWriter.holds_bag(changed["bag"]):
                    raise ParameterError(f"parameter 'bag' is {changed['bag']!r}; a bag is "
                                         "already there")
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, parameters) -> None:
        if not any(p.name == "bag" for p in parameters):
            return
        if self.closing is not None:
            self.closing[0].finish()
        self.sink.flush_trials = False  # what comes late of its run is written as it comes
        self.closing = (self.sink, self.flushed_ns)
        self.sink = self._open(self.get_parameter("bag").value,
                               self.get_parameter("custom_data").value)
        self._publish_status()

    def _on_matched(self, topic: str):
        def matched(info) -> None:
            self.matched[topic] = info.total_count  # ever: a new publisher always adds one
            self._publish_status()
        return matched

    def _publish_status(self) -> None:
        """The matches each open topic's reader has made, the bag being written and the
        last trial end written whole to it."""
        self.status_pub.publish(contract.status_array(
            0, protocol.RECORDER_STATUS, "recording",
            {**self.matched, "pid": os.getpid(), "bag": str(self.sink.writer.directory),
             "flushed_ns": self.flushed_ns}))

    def _offered(self, topic: str) -> tuple[list[dict], str]:
        """The QoS the topic's publishers offer and its type hash, as DDS reports them (the
        contract's profile while none is matched)."""
        publishers = self.get_publishers_info_by_topic(topic)
        profiles = [p.qos_profile for p in publishers] or [contract.TOPICS[topic][1]]
        return (rosbag2.qos_dicts(profiles),
                str(publishers[0].topic_type_hash) if publishers else "")

    def _writer_for(self, topic: str):
        step_stamped = topic in STEP_STAMPED_TOPICS
        # a diagnoser's verdicts carry the stamps of the steps they follow
        floored = step_stamped or topic == protocol.DIAGNOSIS

        announcement = topic in (protocol.LEAK, protocol.DIAGNOSIS)

        def write(data: bytes) -> None:
            if floored and cdr.stamp_ns(data) <= self.after_ns:
                return  # a step the bag holds already, or of a trial that runs again
            if announcement and topic in self.announced_up_to and \
                    _scenario_id(data) <= self.announced_up_to[topic]:
                return  # an announcement the bag holds already
            if (self.closing is not None and step_stamped
                    and cdr.stamp_ns(data) <= self.closing[1]):
                self.closing[0].put(topic, data)  # a late one of its run
                return
            if self.sink.writer.finished:
                return
            if self.sink.put(topic, data):  # a trial is whole
                self._trial_whole()
        return write

    def _trial_whole(self) -> None:
        self.flushed_ns = self.sink.flushed_ns
        if self.closing is not None:  # the new bag has a trial whole: none is late
            self.closing[0].finish()
            self.closing = None
        self._publish_status()

    def _flush_overdue(self) -> None:
        """A trial whose answers have not all come in a whole look's time is whole as it
        is (their writer may write them for some commands only)."""
        pending, self.pending_ns = self.pending_ns, self.sink.flush_at_ns
        if pending is not None and pending == self.sink.flush_at_ns and \
                not self.sink.writer.finished and self.sink.flush_overdue():
            self.pending_ns = None
            self._trial_whole()

    def finish(self) -> None:
        if self.closing is not None:
            self.closing[0].finish()
        self.sink.finish()

    def drain(self, spin, quiet: float = 0.3, longest: float = 10.0) -> None:
        """Spin until nothing has arrived for ``quiet`` seconds (at most ``longest``), or
        until no other node writes a recorded topic any more and what was queued is
        taken. A node that stops first waits for its readers to acknowledge what it sent
        (a graph stops the recorder last): once its writers are gone, all it sent is in."""
        deadline = time.monotonic() + longest
        last_count, last_change = self.sink.writer.written, time.monotonic()
        while time.monotonic() < deadline and time.monotonic() - last_change < quiet:
            writers = self.writers_left()  # before the spin, which then takes what they left
            spin(0.02)
            if self.sink.writer.written != last_count:
                last_count, last_change = self.sink.writer.written, time.monotonic()
            elif not writers:
                return

    def writers_left(self) -> bool:
        """Whether another node still publishes a recorded topic."""
        me = (self.get_name(), self.get_namespace())
        return any((info.node_name, info.node_namespace) != me
                       for topic in contract.TOPICS
                       for info in self.get_publishers_info_by_topic(topic))

    def destroy_node(self):
        self.finish()
        return super().destroy_node()


def main(args=None):
    """Like every node's main, except that a stop signal does not end the recording at
    once: what DDS has already delivered to our readers is taken and written first (a
    recorder that lags behind the plant would otherwise drop its queue on the floor).
    It takes in batches (``BATCH_EVERY``): nobody waits on it within a step."""
    run_node(RecorderNode, "recorder", args, before_stop=lambda node, spin: node.drain(spin),
             batch_every=BATCH_EVERY, about=helptext.summary(__doc__), table=PARAMETERS)
