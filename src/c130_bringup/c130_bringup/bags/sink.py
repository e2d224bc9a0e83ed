"""What the recorder does with each message of the contract, for both transports: the
recorder node hands it what DDS delivers, the in-process transport what it encodes, both
as CDR bytes. A topic's channel is added on its first message, with the QoS its writers
offer; a bag read while it grows has its chunk finished as soon as a trial is whole (its
end event, its final state on every plant stream and the answers to the last command it
took are in: topics arrive in no fixed order), so after a kill every finished trial is
readable whole.
"""
from __future__ import annotations

from collections.abc import Callable

from c130_bringup.bags.writer import BagWriter
from c130_fuel_sim import cdr, protocol

#: What the plant publishes at every step, stamped with that step's sim time.
PLANT_STATE_TOPICS = (protocol.CLOCK, protocol.TRUE_LEVELS, protocol.VALVES,
                      protocol.IMBALANCE, protocol.LEVELS, protocol.HEALTH)
#: Topics whose header stamp is a plant step's sim time (the rest carry a wall-clock or no
#: meaningful stamp): on these the stamp says which bag a message belongs to.
STEP_STAMPED_TOPICS = PLANT_STATE_TOPICS + (protocol.TRIAL_EVENTS, protocol.VALVE_CMD,
                                            protocol.DECISIONS, protocol.ESTIMATED_LEVELS)

#: What answers a measurement, stamped with it, from other writers than the trial's end:
#: the command, its decision's cost and the plant's record of applying it. The answers to
#: a trial's last command may come after its end (a recorder killed then lost a trial's
#: last decision while the trial was counted whole). A command the plant took is on the
#: command topic and in its /fuel/applied records; a decision only where its controller
#: writes them (ours does, a user's node need not).
ANSWER_TOPICS = (protocol.VALVE_CMD, protocol.DECISIONS, protocol.APPLIED)

#: A topic's offered QoS (``rosbag2.qos_dicts``) and type hash, as the bag records them.
Offered = Callable[[str], tuple[list[dict], str]]


class BagSink:
    def __init__(self, writer: BagWriter, offered: Offered, flush_trials: bool = True):
        """``flush_trials``: finish the chunk at every whole trial (a bag others read while
        it grows; a kill loses nothing before it). Off for a bag nobody reads before it
        is finished: rewriting metadata.yaml at each trial was a third of its cost."""
        self.writer, self.offered, self.flush_trials = writer, offered, flush_trials
        self.latest_state: dict[str, int] = {}
        self.latest_answer: dict[str, int] = {}
        self.trial_start_ns = -1
        self.flush_at_ns: int | None = None
        self.answered_ns = -1
        """The stamp of the last command the ended trial took: its answers are due."""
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
        elif topic in ANSWER_TOPICS:
            self.latest_answer[topic] = max(self.latest_answer.get(topic, -1),
                                            cdr.stamp_ns(data))
        elif topic == protocol.TRIAL_EVENTS:
            status = cdr.first_status(data)
            if status == (protocol.TRIAL_STATUS, protocol.TRIAL_STARTED):
                # what is still due of the trial before is not coming (a command the
                # plant took may have no decision): that trial is whole as it is
                whole = self.flush_overdue()
                self.trial_start_ns = cdr.stamp_ns(data)
                return whole
            elif status == (protocol.TRIAL_STATUS, protocol.TRIAL_ENDED):
                self.flush_at_ns = cdr.stamp_ns(data)
                ended = protocol.find_status(cdr.decode_diagnostic_array(data),
                                             protocol.TRIAL_STATUS) or {}
                after = int(ended.get("last_command_after_ns", -1))
                self.answered_ns = self.trial_start_ns + after if after >= 0 else -1
        if self.flush_at_ns is None or not self._states_in(self.flush_at_ns) or \
                not self._answers_in():
            return False
        self._flush(self.flush_at_ns)
        return True

    def _states_in(self, at_ns: int) -> bool:
        return all(self.latest_state.get(t, -1) >= at_ns for t in PLANT_STATE_TOPICS)

    def _answers_in(self) -> bool:
        """Whether the answers to the ended trial's last command are in: the command and
        the plant's record always, the decision where the bag has had any (topics come in
        no fixed order, so a trial's own may all come after its end: the first trial of a
        bag is not waited for there)."""
        due = [protocol.VALVE_CMD, protocol.APPLIED] + \
            ([protocol.DECISIONS] if protocol.DECISIONS in self.latest_answer else [])
        return all(self.latest_answer.get(t, -1) >= self.answered_ns for t in due)

    def flush_overdue(self) -> bool:
        """Finish a trial whose end and final states are in though answers it took are
        not, after its recorder has waited long enough for them (a user's controller that
        writes decisions for some commands only); whether a trial was made whole."""
        if self.flush_at_ns is None or not self._states_in(self.flush_at_ns):
            return False
        self._flush(self.flush_at_ns)
        return True

    def _flush(self, at_ns: int) -> None:
        self.flushed_ns, self.flush_at_ns = at_ns, None
        self.writer.flush()

    def finish(self) -> None:
        self.writer.finish()
