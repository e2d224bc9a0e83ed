"""A campaign's jobs as Ray actors (``campaign --executor ray [--address ADDRESS]``).

Each of ``--jobs`` is one actor, on a worker of the cluster: it runs its conditions one
after another exactly as a local job does (through a DDS graph on that worker's
localhost, on a domain claimed there, kept from one condition to the next; or
in-process), each into a scratch directory it returns packed, with the job's node logs so
far, once its bag is finished; the driver unpacks it under ``--out``. Resume is the driver's: a condition whose
``condition.json`` there has an unchanged identity is kept and never sent. With no
address a local Ray instance is started (and stopped at the end); an address joins an
existing cluster, whose workers need this project installed as here (the venv and the
built workspace, with ``ros2_ws/setup.bash`` sourced in the environment the workers start
from).
"""
from __future__ import annotations

import io
import json
import shutil
import tarfile
import tempfile
import threading
from pathlib import Path

import ray
from mcap.writer import MCAP0_MAGIC as MCAP_MAGIC

from c130_bringup.bags.rosbag2 import bag_files
from c130_bringup.campaign import runner
from c130_bringup.campaign.progress import Progress
from c130_bringup.experiment.conditions import Condition
from c130_bringup.experiment.config import Campaign


def _pack(directory: Path) -> bytes:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as archive:
        archive.add(directory, arcname=directory.name)
    return buffer.getvalue()


@ray.remote(num_cpus=1)
class _JobActor:
    """One job on a worker: its graph kept from condition to condition. A condition's
    directory goes back once its bag is finished: the recorder finishes a bag when the
    next one has its first trial whole (a late message of the last trial may still come),
    or when the graph stops."""

    def __init__(self, campaign: Campaign):
        self.campaign = campaign
        self.scratch = Path(tempfile.mkdtemp(prefix="c130_job_"))
        self.job = runner.Job(campaign, self.scratch / "logs")
        self.pending: list[str] = []  # conditions run whose bags may still be written

    def run(self, condition: Condition, transport: str) -> tuple[dict, list[bytes]]:
        """The condition run here: its record, and the directories packed of the
        conditions (this one or earlier ones) whose bags are finished now."""
        with open("/dev/null", "w") as quiet:
            record = runner.run_condition(
                self.campaign, condition, self.scratch, Progress(condition.trials, stream=quiet),
                threading.Event(), transport, job=self.job if transport == "dds" else None)
        self.pending.append(condition.name)
        return record, self._finished(all_of_them=self.job.graph is None)

    def close(self) -> list[bytes]:
        """Stop the graph (the recorder finishes every bag): what is left, packed."""
        try:
            self.job.close()
            return self._finished(all_of_them=True)
        finally:
            shutil.rmtree(self.scratch, ignore_errors=True)

    def _finished(self, all_of_them: bool) -> list[bytes]:
        packed = []
        for name in list(self.pending):
            directory = self.scratch / name
            if all_of_them or _bag_finished(directory / "bag"):
                if self.job.logs.exists():  # the job's logs so far, where the driver finds them
                    shutil.copytree(self.job.logs, directory / "logs", dirs_exist_ok=True)
                    marker = directory / runner.MARKER
                    record = json.loads(marker.read_text())
                    marker.write_text(json.dumps({**record, "logs": "logs"}, indent=1))
                packed.append(_pack(directory))
                shutil.rmtree(directory)
                self.pending.remove(name)
        return packed


def _bag_finished(bag: Path) -> bool:
    """Whether the bag's last file ends with MCAP's closing magic (the recorder finished
    it; a split bag's earlier files were finished when the next was begun)."""
    files = bag_files(bag)
    if not files:
        return True  # no bag: nothing more will be written
    with open(files[-1], "rb") as stream:
        stream.seek(0, 2)
        if stream.tell() < len(MCAP_MAGIC):
            return False
        stream.seek(-len(MCAP_MAGIC), 2)
        return stream.read() == MCAP_MAGIC


class RayJob:
    """A job of the campaign, as an actor; ``serving`` is the condition it ran last."""

    def __init__(self, campaign: Campaign, out: Path):
        # ray.remote made the class an actor class; mypy keeps a decorated class's own type
        self.actor = _JobActor.remote(campaign)  # type: ignore[attr-defined]
        self.out = out
        self.serving: Condition | None = None

    def run(self, condition: Condition, transport: str) -> dict:
        self.serving = condition
        record, packed = ray.get(self.actor.run.remote(condition, transport))
        self._unpack(packed)
        return record

    def _unpack(self, packed: list[bytes]) -> None:
        for data in packed:
            with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as archive:
                archive.extractall(self.out, filter="data")

    def close(self) -> None:
        try:
            self._unpack(ray.get(self.actor.close.remote()))
        finally:
            ray.kill(self.actor)


class RayCluster:
    def __init__(self, address: str | None = None):
        self.started_here = not ray.is_initialized()
        if self.started_here:
            ray.init(address=address, include_dashboard=False, log_to_driver=False,
                     configure_logging=False)

    def job(self, campaign: Campaign, out: Path) -> RayJob:
        return RayJob(campaign, out)

    def run_condition(self, campaign: Campaign, condition: Condition, out: Path,
                      progress: Progress, transport: str, job: RayJob) -> dict:
        """The condition's result: kept, or run by ``job`` (its directory comes back under
        ``out`` when its bag is finished, at the latest when the job is closed). A
        condition whose trials grew runs them all again: its bag is on the driver, the job's
        worker starts from nothing."""
        kept = runner.resumed(campaign, condition, out, progress, transport, grow=False)
        if kept.record is not None:
            return kept.record
        record = job.run(condition, transport)
        progress.advance(len(record["trials"]))
        return record

    def close(self) -> None:
        if self.started_here:
            ray.shutdown()
