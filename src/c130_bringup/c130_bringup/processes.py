"""Nodes as child processes started through ``ros2 run``, always reaped.

Each child gets its own session (process group), so stopping it reaches everything it
started; stopping escalates SIGINT -> SIGTERM -> SIGKILL so nothing is ever left behind.
"""
from __future__ import annotations

import os
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass, field


def ros_args(params: dict | None = None, params_file: str | None = None) -> list[str]:
    """``--ros-args`` for a params file and ``name:=value`` overrides (in that order, so
    the overrides win)."""
    args = []
    if params_file:
        args += ["--params-file", str(params_file)]
    for name, value in (params or {}).items():
        args += ["-p", f"{name}:={_param_text(value)}"]
    return ["--ros-args", *args] if args else []


def _param_text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_param_text(v) for v in value) + "]"
    return str(value)


@dataclass
class NodeProcess:
    """``ros2 run package executable [args]`` as a child process."""

    package: str
    executable: str
    args: list[str] = field(default_factory=list)
    env: dict[str, str] | None = None
    log_path: str | None = None

    def start(self) -> "NodeProcess":
        env = {**os.environ, **(self.env or {})}
        if self.log_path is None:  # a file, not a pipe: a chatty node can never block on it
            fd, self.log_path = tempfile.mkstemp(prefix=f"{self.executable}-", suffix=".log")
            os.close(fd)
        with open(self.log_path, "w") as log:
            self.proc = subprocess.Popen(
                ["ros2", "run", self.package, self.executable, *self.args], env=env,
                stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                start_new_session=True)
        return self

    @property
    def name(self) -> str:
        return f"{self.package}/{self.executable}"

    def poll(self) -> int | None:
        return self.proc.poll()

    def stop(self, grace: float = 5.0) -> int:
        """SIGINT, then SIGTERM, then SIGKILL to the whole group; returns the exit code."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                continue
        code = self.proc.wait()
        try:  # children the node itself started, should it have left any
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        return code

    def output(self) -> str:
        """Everything the process has written to stdout and stderr so far."""
        with open(self.log_path) as log:
            return log.read()


def wait_for(condition, timeout: float, interval: float = 0.002) -> bool:
    """Poll ``condition`` until it is true or ``timeout`` seconds (monotonic) pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(interval)
    return bool(condition())
