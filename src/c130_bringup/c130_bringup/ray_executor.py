"""A campaign's conditions as Ray tasks (``campaign --executor ray [--address ADDRESS]``).

Each condition is one task: on its worker it runs exactly as ``campaign`` runs it here (its
own DDS graph on that worker's localhost, on a domain claimed there, or in-process) into a
scratch directory, and returns that directory packed; the driver unpacks it under
``--out``. Resume is the driver's: a condition whose ``condition.json`` there has an
unchanged identity is kept and never sent. With no address a local Ray instance is
started (and stopped at the end); an address joins an existing cluster, whose workers
need this project installed as here (the venv and the built workspace, with
``ros2_ws/setup.bash`` sourced in the environment the workers start from).
"""
from __future__ import annotations

import io
import json
import tarfile
import tempfile
import threading
from pathlib import Path

import ray

from .experiment import Campaign, Condition
from .progress import Progress


def _pack(directory: Path) -> bytes:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as archive:
        archive.add(directory, arcname=directory.name)
    return buffer.getvalue()


@ray.remote(num_cpus=1)
def _condition_task(campaign: Campaign, condition: Condition, transport: str) -> bytes:
    """The condition run on this worker, its directory packed."""
    from . import campaign as runner  # the worker's own copy of the project
    with tempfile.TemporaryDirectory() as scratch, open("/dev/null", "w") as quiet:
        runner.run_condition(campaign, condition, Path(scratch), Progress(condition.trials,
                                                                          stream=quiet),
                             threading.Event(), transport)
        return _pack(Path(scratch) / condition.name)


class RayCluster:
    def __init__(self, address: str | None = None):
        self.started_here = not ray.is_initialized()
        if self.started_here:
            ray.init(address=address, include_dashboard=False, log_to_driver=False,
                     configure_logging=False)

    def run_condition(self, campaign: Campaign, condition: Condition, out: Path,
                      progress: Progress, transport: str) -> dict:
        """The condition's result: kept, or run on a worker and unpacked under ``out``."""
        from .campaign import MARKER, resumed
        kept = resumed(campaign, condition, out, progress, transport)
        if kept is not None:
            return kept
        packed = ray.get(_condition_task.remote(campaign, condition, transport))
        with tarfile.open(fileobj=io.BytesIO(packed), mode="r:gz") as archive:
            archive.extractall(out, filter="data")
        record = json.loads((out / condition.name / MARKER).read_text())
        progress.advance(len(record["trials"]))
        return record

    def close(self) -> None:
        if self.started_here:
            ray.shutdown()
