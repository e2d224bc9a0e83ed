"""What the recorder does with each message of the contract, for both transports: the
recorder node hands it what DDS delivers, the in-process transport what it encodes, both
as CDR bytes. A topic's channel is added on its first message, with the QoS its writers
offer; a bag read while it grows has its chunk finished as soon as a trial is whole (its
end event and its final state on every plant stream are in: topics arrive in no fixed
order), so after a kill every finished trial is readable whole.
"""
from __future__ import annotations

from collections.abc import Callable

from c130_bringup.bags import cdr
from c130_bringup.bags.writer import BagWriter
from c130_fuel_sim import protocol

#: What the plant publishes at every step, stamped with that step's sim time.
PLANT_STATE_TOPICS = (protocol.CLOCK, protocol.TRUE_LEVELS, protocol.VALVES,
                      protocol.IMBALANCE, protocol.LEVELS, protocol.HEALTH)
#: Topics whose header stamp is a plant step's sim time (the rest carry a wall-clock or no
#: meaningful stamp): on these the stamp says which bag a message belongs to.
STEP_STAMPED_TOPICS = PLANT_STATE_TOPICS + (protocol.TRIAL_EVENTS, protocol.VALVE_CMD,
                                            protocol.DECISIONS, protocol.ESTIMATED_LEVELS)

#: A topic's offered QoS (``rosbag2.qos_dicts``) and type hash, as the bag records them.
Offered = Callable[[str], tuple[list[dict], str]]


class BagSink:
    def __init__(self, writer: BagWriter, offered: Offered, flush_trials: bool = True):
        """``flush_trials``: finish the chunk at every whole trial (a bag others read while
        it grows; a kill loses nothing before it). Off for a bag nobody reads before it
        is finished: rewriting metadata.yaml at each trial was a third of its cost."""
        self.writer, self.offered, self.flush_trials = writer, offered, flush_trials
        self.latest_state: dict[str, int] = {}
        self.flush_at_ns: int | None = None
        self.flushed_ns = -1
        """The stamp of the last trial end written whole."""

    def put(self, topic: str, data: bytes) -> bool:
        """One message; whether a trial was made whole by it (the chunk then finished)."""
        writer = self.writer
        if not writer.has_channel(topic):
            qos, type_hash = self.offered(topic)
            writer.add_channel(topic, protocol.TOPIC_TYPES[topic], qos, type_hash)
        writer.write(topic, data)
        if not self.flush_trials:
            return False
        if topic in PLANT_STATE_TOPICS:
            self.latest_state[topic] = cdr.stamp_ns(data)
        elif topic == protocol.TRIAL_EVENTS and \
                cdr.first_status(data) == (protocol.TRIAL_STATUS, protocol.TRIAL_ENDED):
            self.flush_at_ns = cdr.stamp_ns(data)
        if self.flush_at_ns is None or any(self.latest_state.get(t, -1) < self.flush_at_ns
                                           for t in PLANT_STATE_TOPICS):
            return False
        self.flushed_ns, self.flush_at_ns = self.flush_at_ns, None
        writer.flush()
        return True

    def finish(self) -> None:
        self.writer.finish()
