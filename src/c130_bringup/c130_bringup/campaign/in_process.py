"""A campaign's condition without the middleware (``campaign --transport in-process``): the
graph's own stream.

``simulate_trial`` is a condition's trial stepped in this process by the one in-process
harness (``closed_loop.simulate``), with the graph's plant, controller, estimator,
diagnoser and seeds: a lockstep trial through DDS gives exactly this trajectory.
``InProcessGraph`` turns each trial into what the graph's nodes would publish, in the
order a lockstep graph publishes it, as (topic, CDR bytes) with the graph's stamps and
trial frames: the fault injector's announcements, the plant's streams (its faults' health
too) and trial events (built by the plant node's own ``TrialAccount``), the controller's commands and
decisions, the estimator's estimates and the diagnoser's verdicts. ``run_condition``
writes that stream through the recorder's own sink (``bags.sink``) and reads each trial's
record from its events (``experiment.records``), as the graph's trial client does;
``evaluate`` cannot tell the transports apart (``tests/test_campaign.py``).

What a run through DDS has and this has not: wall-clock deadlines (none can be missed
here), the middleware's cost, dying and restarted nodes, and nodes of the user's own
(a condition with ``command`` needs the graph). The plant's response time is here the
controller's own decision time.
"""
from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import asdict
from pathlib import Path

from c130_bringup.bags import rosbag2
from c130_bringup.bags.sink import BagSink
from c130_bringup.bags.writer import BagWriter
from c130_bringup.experiment.conditions import Condition
from c130_bringup.experiment.config import Campaign
from c130_bringup.experiment.identity import bag_custom_data
from c130_bringup.experiment.records import TrialResult
from c130_fuel_sim import cdr, faults, model, parameters, protocol
from c130_fuel_sim.plant import NoiseSpec
from c130_fuel_sim.scenarios import FaultDraw, diagnosed
from c130_fuel_sim.trial_account import TrialAccount
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import ClosedLoopRun, simulate
from c130_ftc_controllers.diagnoser import DIAGNOSER, Diagnoser, DiagnoserConfig, found_fields
from c130_ftc_controllers.estimator import ESTIMATOR, EstimatorConfig, LevelEstimator
from c130_ftc_controllers.prognoser import (
    PROGNOSER,
    Prognoser,
    PrognoserConfig,
    Prognosis,
    follow_run,
    told_at_each_step,
)


def simulate_trial(condition: Condition, scenario, plant_seed: int,
                   controller_seed: int) -> ClosedLoopRun:
    """The graph's trial of ``scenario`` with the plant seeded ``plant_seed`` (the campaign
    seed plus the trial number) and the controller seeded as its node seeds itself; the
    run says why when the controller refuses it."""
    controller = registry.build(condition.controller, seed=controller_seed,
                                **condition.controller_params())
    estimator = diagnoser = None
    if condition.estimator != "none":
        values = parameters.resolve(ESTIMATOR, condition.estimator_params())
        estimator = LevelEstimator(EstimatorConfig.from_values(values, condition.dt))
    if condition.diagnosis.by_diagnoser:
        values = parameters.resolve(DIAGNOSER, condition.diagnoser_params())
        diagnoser = Diagnoser(DiagnoserConfig.from_values(values, condition.dt))
    return simulate(controller, scenario, NoiseSpec(condition.noise, condition.noise_mode),
                    plant_seed, controller_seed, condition.dt, condition.detection_delay,
                    condition.told_fault(), estimator, diagnoser,
                    control_period=condition.period, command_delay=condition.command_delay,
                    compute_scale=condition.compute_scale,
                    diagnosis_wait=condition.diagnosis_wait)


def prognoser_of(condition: Condition, seed: int) -> Prognoser | None:
    """The condition's prognoser, as its node is started (None: nobody predicts)."""
    if condition.prognoser == "none":
        return None
    if condition.prognoser_command:
        raise ValueError(f"{condition.name}: a prognoser of your own (prognoser_command) "
                         "runs only through the DDS graph")
    return Prognoser(PrognoserConfig.from_values(
        parameters.resolve(PROGNOSER, condition.prognoser_params(seed))))


def predicted(condition: Condition, prognoser: Prognoser, scenario: faults.Scenario,
              run: ClosedLoopRun, plant_seed: int) -> list[Prognosis]:
    """The prognoses of a trial at each of its measurements, told what its controller was
    told (the oracle's announcement, or the diagnoser's verdicts), as the node makes them."""
    told = diagnosed(scenario, condition.told_fault()).delayed(
        condition.detection_delay * condition.period)
    return follow_run(prognoser, run, told_at_each_step(run, told, condition.diagnosis_wait),
                      plant_seed, condition.command_delay)


class InProcessGraph:
    """The stream of one condition's trials (``messages``) from trial ``first`` on, after
    the stamp ``after_ns`` (a condition that grew: its earlier trials' newest); ``compute_s``
    holds, by trial, the CPU seconds its cores took (the harness alone, the stream not
    included)."""

    def __init__(self, campaign: Campaign, condition: Condition, first: int = 0,
                 after_ns: int = -1):
        if why := condition.needs_the_graph():
            raise ValueError(f"{condition.name}: {why} runs only through the DDS graph")
        self.campaign, self.condition, self.first = campaign, condition, first
        self.after_ns = after_ns
        self.compute_s: dict[int, float] = {}

    def messages(self) -> Iterator[tuple[str, bytes]]:
        campaign, condition = self.campaign, self.condition
        draw = FaultDraw(campaign.fault_draw, 0, campaign.faults, campaign.seed)
        for _ in range(self.first):
            draw.next()
        # the global step of the trial's first state: the plant never reuses one
        step = -1 if self.after_ns < 0 else round(self.after_ns / (condition.dt * 1e9))
        prognoser = prognoser_of(condition, campaign.seed)
        for trial in range(self.first, condition.trials):
            scenario, seed = faults.parse(draw.next()), campaign.seed + trial
            step += 1
            yield from self._injector(scenario, trial)
            computing = time.process_time()
            run = simulate_trial(condition, scenario, seed, campaign.seed)
            self.compute_s[trial] = time.process_time() - computing
            account = TrialAccount(condition.name, trial, seed, scenario, trial,
                                   NoiseSpec(condition.noise, condition.noise_mode),
                                   "lockstep", condition.dt, condition.period,
                                   condition.command_delay, condition.compute_scale)
            prognoses = [] if prognoser is None else predicted(condition, prognoser,
                                                               scenario, run, seed)
            yield from self._trial(account, run, step, prognoses)
            step += len(run.valves)

    def _ns(self, step: int) -> int:
        return protocol.sim_time_ns(step, self.condition.dt)

    def _injector(self, scenario: faults.Scenario, scenario_id: int
                  ) -> Iterator[tuple[str, bytes]]:
        """The fault injector's announcements: the scenario, and an oracle's diagnosis."""
        condition = self.condition
        yield protocol.LEAK, cdr.encode_diagnostic_array(
            protocol.leak_announcement(0, scenario, scenario_id))
        if not condition.diagnosis.by_diagnoser:
            told = diagnosed(scenario, condition.told_fault())
            yield protocol.DIAGNOSIS, cdr.encode_diagnostic_array(
                protocol.diagnosis_announcement(0, told.delayed(
                    condition.detection_delay * condition.period), scenario_id))

    def _trial(self, account: TrialAccount, run: ClosedLoopRun, start: int,
               prognoses: list[Prognosis]) -> Iterator[tuple[str, bytes]]:
        """What the graph publishes of a trial whose first state is the global substep
        ``start``: its measurements every control period, every substep's state, and a
        prognosis of each measurement (if anyone predicts)."""
        condition, substeps = self.condition, len(run.valves)
        per_period = round(condition.period / condition.dt)
        steps = len(run.decisions)
        start_ns = self._ns(start)
        yield protocol.TRIAL_EVENTS, cdr.encode_diagnostic_array(account.started(start_ns))
        for k, found in enumerate(run.diagnoses):  # a diagnoser's: at the start, then a step
            yield protocol.DIAGNOSIS, cdr.encode_diagnostic_array(protocol.diagnosis_announcement(
                self._ns(start + max(k - 1, 0) * per_period), found.scenario,
                account.scenario_id, found_fields(found)))
        frame = protocol.trial_frame(account.trial, condition.name, start_ns)
        encode = cdr.encode_channels
        scenario = account.scenario
        health = scenario.health_channels()
        published = 0  # substeps
        for k in range(steps + 1):
            measured = min(k * per_period, substeps)
            ns = self._ns(start + measured)
            yield protocol.LEVELS, encode(ns, model.TANKS, run.measured_levels[k], frame)
            yield protocol.CLOCK, cdr.encode_clock_at(ns)
            yield protocol.HEALTH, encode(ns, health, scenario.health(measured * condition.dt),
                                          frame)
            for i in range(published, measured + 1):
                at, true_levels = self._ns(start + i), run.true_levels[i]
                yield protocol.TRUE_LEVELS, encode(at, model.TANKS, true_levels, frame)
                yield protocol.VALVES, encode(at, model.VALVES, run.valves[i - 1] if i
                                              else [0.0] * model.N_TANKS, frame)
                yield protocol.IMBALANCE, encode(at, protocol.IMBALANCE_CHANNELS,
                                                 [float(model.imbalance(true_levels))], frame)
            published = measured + 1
            if condition.estimator != "none":
                yield protocol.ESTIMATED_LEVELS, encode(ns, model.TANKS, run.shown_levels[k],
                                                        frame)
            if k < len(prognoses):
                yield protocol.PROGNOSIS, encode(ns, protocol.PROGNOSIS_CHANNELS,
                                                 prognoses[k].channels(), frame)
            if k < steps:  # the graph's controller may answer the final state: ignored
                decision = run.decisions[k]
                yield protocol.VALVE_CMD, encode(ns, model.VALVES, decision.valves,
                                                 condition.controller)
                yield protocol.DECISIONS, encode(
                    ns, protocol.DECISION_CHANNELS,
                    [decision.action, run.decision_ms[k], decision.model_evaluations],
                    condition.controller)
                yield protocol.APPLIED, encode(ns, protocol.APPLIED_CHANNELS,
                                               protocol.applied_record(run.applied[k]), frame)
                account.last_command_ns = ns
        account.substeps = substeps
        account.steps, account.response_ms = steps, list(run.decision_ms)
        if run.refused:
            # the controller's word, and the plant's end of the trial as aborted when the
            # next trial starts (none after a condition's last trial)
            yield protocol.DIAGNOSTICS, cdr.encode_diagnostic_array(protocol.controller_refusal(
                account.trial, condition.name, condition.controller, run.refused))
            if account.trial < condition.trials - 1:
                yield protocol.TRIAL_EVENTS, cdr.encode_diagnostic_array(
                    account.aborted(start_ns))
            return
        yield protocol.TRIAL_EVENTS, cdr.encode_diagnostic_array(
            account.completed(self._ns(start + substeps), run.true_levels))


class TrialRecords:
    """The record of each trial from the events of the stream, as the graph's trial client
    reads them: a controller's refusal, else the trial's end (an end the plant gives a
    refused trial when the next one starts says nothing more)."""

    def __init__(self):
        self.results: dict[int, TrialResult] = {}
        self.started: dict[int, dict[str, str]] = {}

    def see(self, topic: str, data: bytes) -> None:
        if topic == protocol.TRIAL_EVENTS:
            values = protocol.find_status(cdr.decode_diagnostic_array(data),
                                          protocol.TRIAL_STATUS)
            assert values is not None  # every trial event of the stream is a TrialAccount's
            trial = int(values["trial"])
            if values[""] == protocol.TRIAL_STARTED:
                self.started[trial] = values
            elif trial not in self.results:
                self.results[trial] = TrialResult.ended(values)
        elif topic == protocol.DIAGNOSTICS:
            values = protocol.find_status(cdr.decode_diagnostic_array(data),
                                          protocol.CONTROLLER_STATUS)
            if values is not None and "trial" in values:
                trial = int(values["trial"])
                self.results[trial] = TrialResult.refused(self.started[trial], values[""])


def run_condition(campaign: Campaign, condition: Condition, bag: Path, identity: dict,
                  first: int = 0, after_ns: int = -1) -> list[dict]:
    """The trials of ``condition`` from ``first`` on (after the stamp ``after_ns``) into
    the bag ``bag``; the trial records the DDS graph's ``run_trial`` returns, with the CPU
    seconds of each trial's cores."""
    graph = InProcessGraph(campaign, condition, first, after_ns)
    # No flush per trial, as the recorder does for a bag read while it grows: a condition
    # cut short is run again from scratch.
    sink = BagSink(BagWriter(bag, bag_custom_data(condition, identity),
                             library="c130_bringup in-process"),
                   lambda topic: (rosbag2.writer_qos(topic), ""), flush_trials=False)
    records = TrialRecords()
    for topic, data in graph.messages():
        sink.put(topic, data)
        records.see(topic, data)
    sink.finish()
    return [asdict(records.results[trial]) | {"compute_s": graph.compute_s[trial]}
            for trial in sorted(records.results)]
