"""Running a campaign's conditions: each one kept when its identity is unchanged, or run
through the DDS graph of a job or in-process, ``jobs`` at a time; ``campaign.json`` says
what is planned and what each condition did. ``main`` is the command line over it; the
Ray executor runs its jobs' conditions through ``run_condition`` too.
"""
from __future__ import annotations

import json
import shutil
import threading
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from contextlib import AbstractContextManager
from dataclasses import asdict, dataclass, field
from pathlib import Path

from c130_bringup.bags.reader import Bag
from c130_bringup.bags.trials import condition_bags, extent, first_trial, more_trials_bag
from c130_bringup.bags.writer import copy_bag
from c130_bringup.campaign import in_process
from c130_bringup.campaign.progress import Progress
from c130_bringup.experiment.conditions import Condition
from c130_bringup.experiment.config import Campaign
from c130_bringup.experiment.identity import bag_custom_data, identity_changes, identity_digest
from c130_bringup.graph.domains import claimed_domain_id
from c130_bringup.graph.graph import Graph
from c130_bringup.graph.launcher import error_lines, log_sizes
from c130_bringup.graph.roles import GraphFailed

MARKER = "condition.json"


@dataclass
class Resumed:
    """What a condition's directory holds of an earlier run that stands."""

    record: dict | None = None
    """Its result, when it stands whole (its identity is unchanged)."""
    trials: list[dict] = field(default_factory=list)
    """The trials that stand when only the number of trials grew: these, in order; the
    condition runs the ones after them (trials are independent given their seeds)."""


def kept_result(directory: Path, identity: dict) -> tuple[dict | None, str]:
    """The finished result in ``directory`` if its identity is ``identity`` (or one that
    differs from it only in having fewer trials, when ``why`` is empty too); else None
    and why it must run again."""
    marker = directory / MARKER
    if not marker.exists():
        return None, "not run yet" if not directory.exists() else "unfinished"
    kept = json.loads(marker.read_text())
    if kept["status"] != "complete":
        return None, f"the last run {kept['status']}" + (f" ({kept['error']})"
                                                        if kept.get("error") else "")
    changes = identity_changes(kept.get("identity"), identity)
    if changes and not _grown(kept.get("identity"), identity):
        shown = "; ".join(changes[:3]) + (f"; and {len(changes) - 3} more"
                                          if len(changes) > 3 else "")
        return None, f"changed since it ran: {shown}"
    return kept, ""


def _grown(old: dict | None, new: dict) -> bool:
    """Whether ``new`` is ``old`` with more trials and nothing else changed."""
    return bool(old and old.get("trials", 0) < new["trials"] and
                identity_changes({**old, "trials": new["trials"]}, new) == [])


def resumed(campaign: Campaign, condition: Condition, out: Path, progress: Progress,
            transport: str, grow: bool = True) -> Resumed:
    """What stands of the condition's earlier run: all of it (its identity is unchanged),
    or, with ``grow``, its trials when only their number grew (its bag is then kept
    under the new identity: ``grown``); else nothing, after clearing its directory for a
    new run (saying why when there was one)."""
    directory = out / condition.name
    identity = campaign.identity(condition, transport)
    kept, why = kept_result(directory, identity)
    if kept is not None and kept["identity"] == identity:
        progress.note(f"{condition.name}: kept (identity unchanged)")
        progress.advance(condition.trials, skipped=True)
        return Resumed(record=kept)
    if kept is not None and grow:
        standing = len(kept["trials"])
        progress.note(f"{condition.name}: {standing} trials kept from before, "
                      f"{condition.trials - standing} to run (trials {standing} -> "
                      f"{condition.trials})")
        progress.advance(standing, skipped=True)
        grown(directory, condition, identity, standing)
        return Resumed(trials=kept["trials"])
    if kept is not None:
        why = f"changed since it ran: trials {len(kept['trials'])} -> {condition.trials}"
    if why != "not run yet":
        progress.note(f"{condition.name}: running again: {why}")
    if directory.exists():
        shutil.rmtree(directory)  # what is there must not be mixed with this run
    return Resumed()


def grown(directory: Path, condition: Condition, identity: dict, standing: int) -> None:
    """The bags of a condition that grew, rewritten under its new identity: they hold its
    ``standing`` trials, and the new ones go into a bag of their own beside them. A bag
    of trials from ``standing`` on is an earlier growth's whose process was killed (its
    trials are not in condition.json): it goes, and they run again."""
    for bag in condition_bags(directory):
        if (first_trial(bag) or 0) >= standing:
            shutil.rmtree(bag)
            continue
        again = bag.with_name(bag.name + ".partial")
        shutil.rmtree(again, ignore_errors=True)
        copy_bag(bag, again, bag_custom_data(condition, identity))
        shutil.rmtree(bag)
        again.rename(bag)


class Job:
    """One of ``--jobs``: a domain of its own and the graph it keeps from one condition to
    the next (``Graph.switch``), until a condition's graph fails or the campaign ends. Its
    nodes' logs go to ``logs`` (a graph started after a failed one: ``logs/graphN``)."""

    def __init__(self, campaign: Campaign, logs: Path):
        self.campaign, self.logs = campaign, logs
        self.graph: Graph | None = None
        self.graphs = 0
        self._domain: AbstractContextManager[int] | None = None
        self.domain_id: int | None = None

    @property
    def serving(self) -> Condition | None:
        return self.graph.condition if self.graph is not None else None

    def graph_for(self, condition: Condition, directory: Path, bag: Path | None = None) -> Graph:
        """A graph serving ``condition`` into ``directory`` (its bag ``bag``, by default
        ``directory / "bag"``): the job's, switched to it, or a new one."""
        if self.graph is not None:
            self.graph.switch(condition, directory, bag)
            return self.graph
        if self._domain is None:
            self._domain = claimed_domain_id()
            self.domain_id = self._domain.__enter__()
        assert self.domain_id is not None  # claimed with the domain: here, or by a graph before
        campaign, self.graphs = self.campaign, self.graphs + 1
        logs = self.logs if self.graphs == 1 else self.logs / f"graph{self.graphs}"
        self.graph = Graph(condition, directory, self.domain_id, campaign.seed,
                           campaign.faults, campaign.fault_draw, bag=bag,
                           logs=logs).__enter__()
        return self.graph  # (__enter__ stops what it started if it fails)

    def close(self) -> dict[str, int]:
        """Stop the graph and give the domain back; the exit codes of the nodes found dead."""
        died = {}
        try:
            if self.graph is not None:
                self.graph.close()
                died = self.graph.died
        finally:
            self.graph = None
            if self._domain is not None:
                self._domain.__exit__(None, None, None)
                self._domain = None
        return died


def run_condition(campaign: Campaign, condition: Condition, out: Path, progress: Progress,
                  stop: threading.Event, transport: str = "dds",
                  workers: Executor | None = None, job: Job | None = None,
                  grow: bool = True) -> dict:
    """The condition through the DDS graph of ``job`` (a graph of its own without one), or
    in-process (in one of ``workers``, a process pool, when given), unless its result is
    kept; with ``grow``, a condition whose trials only grew runs the new ones alone."""
    earlier = resumed(campaign, condition, out, progress, transport, grow)
    if earlier.record is not None:
        return earlier.record
    directory = out / condition.name
    identity = campaign.identity(condition, transport)
    first = len(earlier.trials)
    bag = more_trials_bag(directory, first)
    after_ns, after_id = extent(map(Bag, condition_bags(directory))) if first else (-1, -1)
    directory.mkdir(parents=True, exist_ok=bool(first))
    trials, status, error, graph, died, domain_id = [], "complete", "", None, {}, None
    logged: dict[str, int] = {}
    marker = directory / MARKER
    if transport == "in-process":
        try:
            trials = workers.submit(in_process.run_condition, campaign, condition, bag,
                                    identity, first, after_ns).result() if workers else \
                in_process.run_condition(campaign, condition, bag, identity, first, after_ns)
        except ValueError as err:
            status, error = "failed", str(err)
        progress.advance(len(trials))
    else:
        own = job is None
        job = job or Job(campaign, directory / "logs")
        logged = log_sizes(job.logs)  # where this condition's lines begin in its job's logs
        try:
            graph = job.graph_for(condition, directory, bag)
            domain_id = job.domain_id
            if first:
                graph.start_at(first, after_ns, after_id)
            for _ in range(first, condition.trials):
                if stop.is_set():
                    raise GraphFailed("interrupted")
                trials.append(asdict(graph.run_trial()))
                progress.advance()
            graph.settle()  # its bag holds every trial whole
            died = graph.dead()
        except GraphFailed as err:
            status, error = "failed", str(err)
            died = job.close()  # the next condition starts a graph of its own
        finally:
            if own:
                died = job.close() or died
    record = {"condition": condition.describe(), "status": status, "error": error,
              "identity": identity, "identity_digest": identity_digest(identity),
              "transport": transport,
              "domain_id": domain_id,
              "logs": str(graph.logs) if graph else "",
              # what its nodes logged at level ERROR while it ran (log: line)
              "log_errors": [{"log": log, "line": line} for log, line in
                             error_lines(graph.logs, logged)] if graph else [],
              "controller_restarts": graph.restarts["controller"] if graph else 0,
              # nodes started again after they died, by role, and the trials run again
              "restarts": dict(graph.restarts) if graph else {},
              "reruns": list(graph.reruns) if graph else [],
              "died": died, "trials": earlier.trials + trials}
    marker.write_text(json.dumps(record, indent=1))
    return record


def summary_line(record: dict) -> str:
    trials = record["trials"]
    completed = [t for t in trials if t["outcome"] == "completed"]
    if completed:
        mean_max = sum(t["max_imbalance"] for t in completed) / len(completed)
        figures = (f"{len(trials)} trials ({len(trials) - len(completed)} failed), mean max "
                   f"imbalance {mean_max:.2f} (completed)")
    elif trials:
        figures = f"{len(trials)} trials, none completed"
    else:
        figures = "no trials"
    state = record["status"] + (f": {record['error']}" if record["error"] else "")
    return f"{record['condition']['condition']:48s} {figures}; {state}"


def _write_plan(out: Path, campaign: Campaign, records: dict[str, dict],
                transport: str) -> None:
    """``campaign.json``: every planned condition, and its outcome once it has one."""
    (out / "campaign.json").write_text(json.dumps({
        "config": campaign.source, "seed": campaign.seed, "faults": list(campaign.faults),
        "fault_draw": campaign.fault_draw, "transport": transport,
        "conditions": [{
            **c.describe(), "planned_trials": c.trials,
            "identity_digest": identity_digest(campaign.identity(c, transport)),
            **({"status": records[c.name]["status"], "error": records[c.name]["error"],
                "trials": len(records[c.name]["trials"])} if c.name in records
               else {"status": "pending"})} for c in campaign.conditions]}, indent=1))


def run_campaign(campaign: Campaign, out: Path, jobs: int, transport: str = "dds",
                 cluster=None) -> list[dict]:
    """Every condition, ``jobs`` at a time: here (a DDS graph per job, or in-process in a
    process pool), or on ``cluster``, the Ray executor's (its actors run a job each on the
    cluster's workers), which is closed at the end."""
    out.mkdir(parents=True, exist_ok=True)
    done: dict[str, dict] = {}
    lock = threading.Lock()
    _write_plan(out, campaign, done, transport)
    progress = Progress(sum(c.trials for c in campaign.conditions))
    stop = threading.Event()
    workers = None
    if cluster is None and transport == "in-process":  # a job is a process of its own
        workers = ProcessPoolExecutor(max_workers=jobs)

    def run(condition: Condition, job) -> dict:
        if cluster is not None:
            record = cluster.run_condition(campaign, condition, out, progress, transport, job)
        else:
            record = run_condition(campaign, condition, out, progress, stop, transport,
                                   workers, job)
        with lock:  # campaign.json says what is finished, even if the campaign is stopped
            done[condition.name] = record
            _write_plan(out, campaign, done, transport)
        return record

    def new_job(index: int):  # a graph kept from condition to condition
        if cluster is not None:
            return cluster.job(campaign, out)
        return Job(campaign, out / "logs" / f"job{index}") if transport == "dds" else None

    try:
        return _run_all(campaign, run, new_job, jobs, stop, progress)
    finally:
        if workers is not None:
            workers.shutdown(cancel_futures=True)
        if cluster is not None:
            cluster.close()


class _Pending:
    """The conditions not started yet. A job takes one its graph serves without new
    processes when there is one (``Graph.same_processes``); else one that no other job's
    graph serves, so the jobs split the controllers between them instead of all moving to
    the next one (each move starts a process: ~1.5 s); else the next in the config's
    order."""

    def __init__(self, conditions):
        self.conditions, self.lock = list(conditions), threading.Lock()
        self.taken: dict[int, Condition] = {}  # by job: what it took last

    def take(self, job: int, serving: Condition | None) -> Condition | None:
        with self.lock:
            if not self.conditions:
                return None
            others = [c for index, c in self.taken.items() if index != job]
            chosen = (next((c for c in self.conditions if serving is not None
                            and Graph.same_processes(serving, c)), None)
                      or next((c for c in self.conditions
                               if not any(Graph.same_processes(o, c) for o in others)), None)
                      or self.conditions[0])
            self.conditions.remove(chosen)
            self.taken[job] = chosen
            return chosen


def _run_all(campaign: Campaign, run, new_job, jobs: int, stop: threading.Event,
             progress: Progress) -> list[dict]:
    """``jobs`` threads, each running conditions one after another until none is left."""
    pending, records = _Pending(campaign.conditions), {}

    def work(index: int) -> None:
        job = new_job(index)
        try:
            while not stop.is_set():
                condition = pending.take(index, job.serving if job is not None else None)
                if condition is None:
                    return
                records[condition.name] = run(condition, job)
        finally:
            if job is not None:
                job.close()

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(work, index) for index in range(jobs)]
        try:
            for future in futures:
                future.result()
        except KeyboardInterrupt:
            stop.set()  # each job ends its trial, records its condition and stops its graph
            raise
    progress.close()
    return [records[c.name] for c in campaign.conditions]


