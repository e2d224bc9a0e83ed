"""Reading our bags back, with no ROS installation: every message decoded from the
definitions the bag itself stores (``mcap_ros2``), and the one way the project cuts a
bag into its trials.

It reads the bag's ``.mcap`` files (one, or a split bag's ``bag_0.mcap``, ``bag_1.mcap``,
... in order) front to back, so a file whose recorder was killed (no summary, perhaps a
torn last record) reads up to its last complete chunk; ``complete`` says whether every
file was finished.

A trial that ran more than once (a node died while it ran, and the graph ran it again
under its number) is in the bag as often as it was started, the earlier starts cut
short: each trial is read as its latest start, with the end and the states stamped from
that start on.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from c130_fuel_sim import model, protocol

from .bag_format import bag_files


@dataclass
class BagMessage:
    topic: str
    log_time_ns: int
    message: object


@dataclass
class RawMessage:
    topic: str
    type_name: str
    log_time_ns: int
    data: bytes


class Bag:
    def __init__(self, directory):
        self.directory = Path(directory)
        self.paths = bag_files(self.directory)
        if not self.paths:
            raise FileNotFoundError(f"no .mcap file in {self.directory}")
        self.path = self.paths[0]
        self.complete = False
        self.metadata: dict[str, dict[str, str]] = {}
        self._schemas: dict[tuple[int, int], Schema] = {}  # by file and id

    def raw_messages(self, topics=None) -> Iterator[RawMessage]:
        """Every message as recorded (CDR bytes), file after file, in file order."""
        finished = 0
        for index, path in enumerate(self.paths):
            finished += yield from self._file_messages(index, path, topics)
        self.complete = finished == len(self.paths)

    def _file_messages(self, index: int, path: Path, topics):
        """The messages of one file; returns whether it was finished."""
        channels: dict[int, tuple[str, int]] = {}
        with open(path, "rb") as stream:
            try:
                for record in StreamReader(stream, skip_magic=False).records:
                    if isinstance(record, Schema):
                        self._schemas[(index, record.id)] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = (record.topic, record.schema_id)
                    elif isinstance(record, Message):
                        topic, schema_id = channels[record.channel_id]
                        if topics is None or topic in topics:
                            yield RawMessage(topic, self._schemas[(index, schema_id)].name,
                                             record.log_time, record.data)
                    elif isinstance(record, Metadata):
                        self.metadata.setdefault(record.name, dict(record.metadata))
                    elif isinstance(record, Footer):
                        return True
            except (McapError, EOFError, ValueError, struct.error):
                pass  # a torn end: everything before it has been read
        return False

    def messages(self, topics=None) -> Iterator[BagMessage]:
        """Every message decoded with the definition stored in the bag."""
        factory, decoders = DecoderFactory(), {}
        for raw in self.raw_messages(topics):
            if raw.type_name not in decoders:
                schema = next(s for s in self._schemas.values() if s.name == raw.type_name)
                decoders[raw.type_name] = factory.decoder_for("cdr", schema)
            yield BagMessage(raw.topic, raw.log_time_ns, decoders[raw.type_name](raw.data))


@dataclass
class RecordedTrial:
    """One trial as its bag holds it. The plant's state messages name their trial in
    ``header.frame_id``; a decision belongs to the step whose stamp it carries."""

    number: int
    started: dict[str, str]
    ended: dict[str, str] | None = None
    """The end event's fields (None: the bag holds no end for this trial)."""
    ended_count: int = 0
    """How many end events the bag holds for its latest start (one, unless something went
    wrong)."""
    stamps: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    true_levels: np.ndarray = field(default_factory=lambda: np.empty((0, model.N_TANKS)))
    decisions: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))
    """One row per step but the last (action, decision ms, model evaluations); NaN where
    the bag holds no decision for that step."""
    controller_errors: list[str] = field(default_factory=list)
    """Why the controller refused this trial, if it did (its /diagnostics statuses)."""
    diagnoses: list[dict[str, str]] = field(default_factory=list)
    """The /fuel/diagnosis statuses of its scenario, in the order they were recorded (one
    from an oracle; a diagnoser may revise)."""
    attempts: int = 1
    """How often the bag saw it start (more than once: it ran again after a node died)."""

    @property
    def scenario(self) -> str:
        """The trial's true scenario, canonical (a bag of an earlier version names the
        paper's fault number: its leak)."""
        return str(protocol.scenario_of(self.ended or self.started))

    @property
    def diagnosed(self) -> str:
        """The last diagnosis of its scenario, canonical ('' if the bag holds none)."""
        return str(self.told()[-1][1]) if self.diagnoses else ""

    def told(self) -> list:
        """Its diagnoses as (decided step, or None for an oracle's; scenario)."""
        return [(protocol.decided_step(v), protocol.scenario_of(v, "effective_step"))
                for v in self.diagnoses]


TRIAL_TOPICS = (protocol.TRIAL_EVENTS, protocol.TRUE_LEVELS, protocol.DECISIONS,
                protocol.DIAGNOSTICS, protocol.DIAGNOSIS)


def recorded_trials(bag: Bag) -> list[RecordedTrial]:
    """Every trial the bag saw start, in order, with what the bag holds of its latest
    start (the trial's events and states are told apart from an earlier start's by their
    stamps, which only grow in a graph's life)."""
    starts: dict[int, list[tuple[int, dict[str, str]]]] = {}
    ends: list[tuple[tuple[str, int], int, dict[str, str]]] = []
    levels: dict[int, dict[int, np.ndarray]] = {}
    decisions: dict[int, np.ndarray] = {}
    errors: dict[tuple[str, int], list[str]] = {}
    diagnoses: dict[int, list[dict[str, str]]] = {}
    for item in bag.messages(TRIAL_TOPICS):
        msg = item.message
        if item.topic == protocol.TRUE_LEVELS:
            named = protocol.trial_of(msg)
            if named is not None:
                levels.setdefault(named[1], {})[protocol.stamp_ns(msg.header.stamp)] = \
                    protocol.read_channels(msg, model.TANKS)
        elif item.topic == protocol.DECISIONS:
            decisions[protocol.stamp_ns(msg.header.stamp)] = \
                protocol.read_channels(msg, protocol.DECISION_CHANNELS)
        elif item.topic == protocol.DIAGNOSIS:
            values = protocol.find_status(msg, protocol.DIAGNOSIS_STATUS)
            if values is not None and "scenario_id" in values:
                diagnoses.setdefault(int(values["scenario_id"]), []).append(values)
        elif item.topic == protocol.DIAGNOSTICS:
            values = protocol.find_status(msg, protocol.CONTROLLER_STATUS)
            if values is not None and "trial" in values:
                # by run too: a restarted controller may refuse an earlier run's trial
                said = errors.setdefault((values.get("run", ""), int(values["trial"])), [])
                if values[""] not in said:  # (and say it again, from the history)
                    said.append(values[""])
        else:
            values = protocol.find_status(msg, protocol.TRIAL_STATUS)
            if values is None:
                continue
            stamp = protocol.stamp_ns(msg.header.stamp)
            if values[""] == protocol.TRIAL_STARTED:
                starts.setdefault(int(values["trial"]), []).append((stamp, values))
            elif values[""] == protocol.TRIAL_ENDED:
                # by run too: a trial the plant ends only when the next run's first trial
                # starts (one its controller refused) has its end in the next run's bag
                ends.append(((values.get("run", ""), int(values["trial"])), stamp, values))
    trials = []
    for number in sorted(starts):
        start_ns, started = max(starts[number], key=lambda start: start[0])
        run = started.get("run", "")
        mine = [(stamp, values) for named, stamp, values in ends
                if named == (run, number) and stamp >= start_ns]
        trial = RecordedTrial(number, started, mine[0][1] if mine else None, len(mine),
                              attempts=len(starts[number]))
        end_ns = mine[0][0] if mine else float("inf")
        series = {s: v for s, v in levels.get(number, {}).items() if start_ns <= s <= end_ns}
        trial.stamps = np.array(sorted(series), dtype=np.int64)
        trial.true_levels = np.array([series[s] for s in trial.stamps]).reshape(-1, model.N_TANKS)
        trial.decisions = np.array([decisions.get(int(s), np.full(3, np.nan))
                                    for s in trial.stamps[:-1]]).reshape(-1, 3)
        trial.controller_errors = errors.get((run, number), [])
        trial.diagnoses = diagnoses.get(int(started.get("scenario_id", -1)), [])
        trials.append(trial)
    return trials
