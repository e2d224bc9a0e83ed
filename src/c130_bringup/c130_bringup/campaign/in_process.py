"""A campaign's condition without the middleware (``campaign --transport in-process``): the
same trials, seeds and cores as its DDS graph, stepped by the one in-process harness, and
the same bag: every topic the graph's recorder would hold for a lockstep run (the plant's
streams, the controller's commands and decisions, the estimator's estimates, the trial
events and the announcements, with the graph's stamps and trial frames), CDR-encoded
from the definitions the bag stores, through the recorder's own ``BagWriter``.
``evaluate`` cannot tell the transports apart, and the trials are the DDS campaign's,
metric for metric (``tests/test_campaign.py``).

What a run through DDS has and this has not: wall-clock deadlines (none can be missed
here), the middleware's cost, dying and restarted nodes, and nodes of the user's own
(a condition with ``command`` needs the graph). The plant's response time is here the
controller's own decision time.
"""
from __future__ import annotations

import json
import struct
import time

from mcap_ros2._dynamic import serialize_dynamic

from c130_bringup.bags import rosbag2
from c130_bringup.bags.writer import BagWriter
from c130_bringup.campaign.in_process_trial import simulate_trial
from c130_bringup.experiment.config import Campaign, Condition, identity_digest
from c130_fuel_sim import faults, metrics, model, protocol
from c130_fuel_sim.scenarios import FaultDraw, diagnosed
from c130_ftc_controllers.diagnoser import found_fields

#: Values of DiagnosticStatus.level.
OK, ERROR = 0, 2


def _time(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _header(ns: int, frame: str = "") -> dict:
    return {"stamp": _time(ns), "frame_id": frame}


def _cdr_string(text: str, out: bytearray) -> None:
    """A CDR string at the end of ``out`` (aligned to 4, length with its NUL)."""
    out += bytes(-(len(out) - 4) % 4)
    data = text.encode()
    out += struct.pack("<I", len(data) + 1) + data + b"\0"


def joint_state(ns: int, names, values, frame: str = "") -> bytes:
    """``contract.channels_msg``, CDR-encoded here: mcap_ros2's generic encoder took 40% of
    an in-process campaign's CPU for this one type (the tests hold the bytes equal to its)."""
    out = bytearray(b"\0\1\0\0")  # little-endian CDR; alignment counts from after this
    out += struct.pack("<iI", ns // 1_000_000_000, ns % 1_000_000_000)
    _cdr_string(frame, out)
    out += bytes(-(len(out) - 4) % 4) + struct.pack("<I", len(names))
    for name in names:
        _cdr_string(name, out)
    out += bytes(-(len(out) - 4) % 4) + struct.pack("<I", len(values))
    if len(values):
        out += bytes(-(len(out) - 4) % 8) + struct.pack(f"<{len(values)}d", *values)
    out += bytes(-(len(out) - 4) % 4) + struct.pack("<II", 0, 0)  # velocity, effort: empty
    return bytes(out)


def status_array(ns: int, name: str, message: str, values: dict, level: int = OK) -> dict:
    """``contract.status_array`` as a plain dict."""
    return {"header": _header(ns), "status": [{
        "level": level, "name": name, "message": message, "hardware_id": "c130_fuel",
        "values": [{"key": k, "value": str(v)} for k, v in values.items()]}]}


class _Bag:
    """The bag of one condition, written as its recorder would have written it."""

    def __init__(self, directory, custom_data: dict):
        self.writer = BagWriter(directory, custom_data, library="c130_bringup in-process")
        self.encoders: dict[str, object] = {}

    def put(self, topic: str, message: dict | bytes) -> None:
        """A message as a plain dict, or already encoded (``joint_state``)."""
        type_name = protocol.TOPIC_TYPES[topic]
        if not isinstance(message, bytes):
            if type_name not in self.encoders:
                self.encoders[type_name] = serialize_dynamic(
                    type_name, rosbag2.message_definition(type_name))[type_name]
            message = self.encoders[type_name](message)
        if not self.writer.has_channel(topic):
            self.writer.add_channel(topic, type_name, rosbag2.writer_qos(topic))
        self.writer.write(topic, message)


def _trial_fields(condition: Condition, trial: int, seed: int, scenario, scenario_id: int,
                  steps: int, response_ms) -> dict:
    """The plant node's trial-event fields (``PlantNode._trial_fields``)."""
    return {"run": condition.name, "trial": trial, "seed": seed,
            **protocol.scenario_fields(scenario), "scenario_id": scenario_id,
            "noise_sigma": condition.noise, "noise_mode": condition.noise_mode,
            "mode": "lockstep", "dt": condition.dt, "steps": steps, "missed_deadlines": 0,
            "rejected_commands": 0, "response_ms": " ".join(f"{ms:.4f}" for ms in response_ms)}


def run_condition(campaign: Campaign, condition: Condition, directory,
                  identity: dict) -> list[dict]:
    """Every trial of ``condition`` into ``directory / "bag"``; returns the trial records
    the DDS graph's ``run_trial`` returns, with the CPU seconds of each trial's cores
    (``compute_s``: the harness alone, the bag not included)."""
    if condition.external:
        raise ValueError(f"{condition.name}: a node of your own (command) runs only through "
                         "the DDS graph")
    bag = _Bag(directory / "bag", {k: str(v) for k, v in {
        **condition.describe(), "identity_digest": identity_digest(identity),
        "identity": json.dumps(identity, sort_keys=True)}.items()})
    draw = FaultDraw(campaign.fault_draw, 0, campaign.faults, campaign.seed)
    dt, step, records = condition.dt, 0, []
    for trial in range(condition.trials):
        scenario, seed = faults.parse(draw.next()), campaign.seed + trial
        step += 1 if trial else 0  # the plant never reuses a stamp
        start = step
        bag.put(protocol.LEAK, status_array(0, protocol.LEAK_STATUS,
                                            *protocol.leak_status(scenario, trial)))
        if condition.diagnosis != "diagnoser":  # the fault injector's announcement
            told = diagnosed(scenario, "none" if condition.diagnosis == "none"
                             else condition.diagnosed_fault)
            bag.put(protocol.DIAGNOSIS, status_array(0, protocol.DIAGNOSIS_STATUS,
                                                     *protocol.diagnosis_status(
                                                         told.delayed(condition.detection_delay),
                                                         trial)))
        computing = time.process_time()
        run = simulate_trial(condition, scenario, seed, campaign.seed)
        compute_s = time.process_time() - computing
        steps = len(run.valves)
        stamp = protocol.sim_time_ns(start, dt)
        bag.put(protocol.TRIAL_EVENTS, status_array(stamp, protocol.TRIAL_STATUS,
                                                    protocol.TRIAL_STARTED, _trial_fields(
                                                        condition, trial, seed, scenario,
                                                        trial, 0, [])))
        frame = protocol.trial_frame(trial, condition.name, stamp)
        for k, found in enumerate(run.diagnoses):  # a diagnoser's: at the start, then a step
            bag.put(protocol.DIAGNOSIS, status_array(
                protocol.sim_time_ns(start + max(k - 1, 0), dt), protocol.DIAGNOSIS_STATUS,
                *protocol.diagnosis_status(found.scenario, trial, found_fields(found))))
        for k in range(steps + 1):
            ns = protocol.sim_time_ns(start + k, dt)
            bag.put(protocol.LEVELS, joint_state(ns, model.TANKS, run.measured_levels[k], frame))
            bag.put(protocol.CLOCK, {"clock": _time(ns)})
            bag.put(protocol.TRUE_LEVELS, joint_state(ns, model.TANKS, run.true_levels[k],
                                                      frame))
            bag.put(protocol.VALVES, joint_state(
                ns, model.VALVES, run.valves[k - 1] if k else [0.0] * model.N_TANKS, frame))
            bag.put(protocol.IMBALANCE, joint_state(ns, protocol.IMBALANCE_CHANNELS,
                                                    [model.imbalance(run.true_levels[k])],
                                                    frame))
            if condition.estimator != "none":
                bag.put(protocol.ESTIMATED_LEVELS,
                        joint_state(ns, model.TANKS, run.shown_levels[k], frame))
            if k < steps:  # the graph's controller may answer the final state: ignored
                decision = run.decisions[k]
                bag.put(protocol.VALVE_CMD, joint_state(ns, model.VALVES, decision.valves,
                                                        condition.controller))
                bag.put(protocol.DECISIONS, joint_state(
                    ns, protocol.DECISION_CHANNELS,
                    [decision.action, run.decision_ms[k], decision.model_evaluations],
                    condition.controller))
        step = start + steps
        fields = _trial_fields(condition, trial, seed, scenario, trial, steps, run.decision_ms)
        if run.refused:
            records.append(_refused(bag, condition, trial, scenario, seed, run.refused,
                                    fields, stamp, last=trial == condition.trials - 1))
            continue
        result = metrics.trial_metrics(run.true_levels)
        bag.put(protocol.TRIAL_EVENTS, status_array(
            protocol.sim_time_ns(step, dt), protocol.TRIAL_STATUS, protocol.TRIAL_ENDED,
            {**fields, "outcome": "completed",
             **{name: repr(result[name]) for name in protocol.END_METRICS}}))
        # No flush per trial, as the recorder does for a bag read while it grows: a
        # condition cut short is run again from scratch, and rewriting metadata.yaml at
        # each trial was a third of the bag's cost.
        records.append({"trial": trial, "fault": str(scenario), "seed": seed, "steps": steps,
                        "outcome": "completed", "reason": "", "missed_deadlines": 0,
                        **{name: result[name] for name in protocol.END_METRICS},
                        "compute_s": compute_s})
    bag.writer.finish()
    return records


def _refused(bag: _Bag, condition: Condition, trial: int, scenario, seed: int, reason: str,
             fields: dict, stamp: int, last: bool) -> dict:
    """A trial the controller refused, as the graph records it: the controller's refusal
    on /diagnostics, and the plant's end of the trial as ``aborted`` when the next trial
    starts (none after a condition's last trial); the graph's record of it."""
    bag.put(protocol.DIAGNOSTICS, status_array(
        0, protocol.CONTROLLER_STATUS, reason,
        {"trial": trial, "run": condition.name, "node": condition.controller}, level=ERROR))
    if not last:
        bag.put(protocol.TRIAL_EVENTS, status_array(
            stamp, protocol.TRIAL_STATUS, protocol.TRIAL_ENDED, {**fields, "outcome": "aborted"}))
    return {"trial": trial, "fault": str(scenario), "seed": seed, "steps": 0,
            "outcome": "failed", "reason": f"controller refused: {reason}",
            "missed_deadlines": 0, **{name: float("nan") for name in protocol.END_METRICS},
            "compute_s": 0.0}
