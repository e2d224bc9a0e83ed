"""Child processes (nodes started through ``ros2 run``, and commands such as a campaign),
always reaped.

Each child gets its own session (process group), so stopping it reaches everything it
started; stopping escalates SIGINT -> SIGTERM -> SIGKILL so nothing is ever left behind.
On Linux a child is also told to take SIGTERM when the thread that started it dies, so
even a parent killed outright (SIGKILL, a test runner's hard timeout) leaves no node.
"""
from __future__ import annotations

import ctypes
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Self

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child, before exec: SIGTERM when the parent goes (the signal survives the
    exec of ``ros2 run``, and of the node it replaces itself with); and the stop signals
    back to their defaults, unblocked. An ignored or blocked signal stays so across exec
    (and Python installs no SIGINT handler when SIGINT is ignored at start-up): under a
    parent that ignores or blocks them (a Ray worker's threads block SIGINT) a node would
    sit out every SIGINT it is stopped with, each stop waiting out its grace period."""
    stops = (signal.SIGINT, signal.SIGTERM)
    for sig in stops:
        signal.signal(sig, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, stops)  # a blocked signal is inherited too
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


def ros_args(params: dict | None = None, params_file: str | None = None) -> list[str]:
    """``--ros-args`` for a params file and ``name:=value`` overrides (in that order, so
    the overrides win)."""
    args = []
    if params_file:
        args += ["--params-file", str(params_file)]
    for name, value in (params or {}).items():
        args += ["-p", f"{name}:={param_text(value)}"]
    return ["--ros-args", *args] if args else []


def param_text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(param_text(v) for v in value) + "]"
    return str(value)


def start(argv, env: dict[str, str] | None = None, **popen) -> subprocess.Popen:
    """``argv`` in a session of its own that dies with us."""
    return subprocess.Popen(argv, env={**os.environ, **(env or {})}, stdin=subprocess.DEVNULL,
                            start_new_session=True, preexec_fn=_die_with_parent, **popen)


def stop(proc: subprocess.Popen, grace: float = 5.0, sent=()) -> int:
    """SIGINT, then SIGTERM, then SIGKILL to the whole group; returns the exit code. A
    signal in ``sent`` was sent already: only its grace is waited (a second SIGINT could
    break a node's own shutdown in the middle)."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if proc.poll() is not None:
            break
        try:
            if sig not in sent:
                os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            continue
    code = proc.wait()
    try:  # children the process itself started, should it have left any
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    if code < 0:  # died of a signal: what its middleware had in /dev/shm stays there
        remove_zombie_shared_memory()
    return code


def remove_zombie_shared_memory() -> None:
    """Remove Fast DDS's shared-memory files that no live process holds. A participant
    keeps ~0.5 MB of RAM in /dev/shm and removes it when it is destroyed; one killed (by
    SIGKILL, or any signal it does not handle) leaves it there for good: a run of our
    tests, which kill nodes on purpose, left 5 such segments, and a machine's /dev/shm
    fills up over runs (a container's default is 64 MB). ``fastdds shm clean``
    (in the Fast DDS wheel) removes exactly the files whose locks nobody holds, which is
    harmless to running nodes."""
    fastdds = shutil.which("fastdds")
    if fastdds is not None:
        subprocess.run([fastdds, "shm", "clean"], stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, timeout=60, check=False)


def run(argv, timeout: float, env: dict[str, str] | None = None,
        grace: float = 30.0) -> subprocess.CompletedProcess:
    """Run a command to its end, capturing its output, like ``subprocess.run``; on a
    timeout it is stopped as above (SIGINT first, so a campaign stops its graphs) before
    ``TimeoutExpired`` is raised, where ``subprocess.run`` would kill the child alone and
    leave the nodes it started running."""
    proc = start(argv, env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except BaseException:  # a timeout, or Ctrl-C on the caller
        stop(proc, grace)
        proc.communicate()
        raise
    return subprocess.CompletedProcess(argv, proc.returncode, out, err)


class ChildProcess:
    """A command as a child process with its output in a log file (a file, not a pipe: a
    chatty node can never block on it), always stopped with its whole group."""

    env: dict[str, str] | None
    log_path: str | None
    if TYPE_CHECKING:  # read only: CommandProcess's field, NodeProcess's property
        @property
        def argv(self) -> list[str]: ...

    def start(self) -> Self:
        if self.log_path is None:
            fd, self.log_path = tempfile.mkstemp(prefix=f"{os.path.basename(self.argv[0])}-",
                                                 suffix=".log")
            os.close(fd)
        with open(self.log_path, "w") as log:
            self.proc = start(self.argv, self.env, stdout=log, stderr=subprocess.STDOUT)
        self.interrupted = False
        return self

    def poll(self) -> int | None:
        return self.proc.poll()

    def interrupt(self) -> None:
        """SIGINT to its group without waiting: it stops while we go on; ``stop`` then
        waits for it (and escalates)."""
        if not self.interrupted and self.proc.poll() is None:
            self.interrupted = True
            try:
                os.killpg(self.proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass

    def stop(self, grace: float = 5.0) -> int:
        return stop(self.proc, grace, sent=(signal.SIGINT,) if self.interrupted else ())

    def output(self) -> str:
        """Everything the process has written to stdout and stderr so far."""
        assert self.log_path is not None  # start chose it
        with open(self.log_path) as log:
            return log.read()


@dataclass
class NodeProcess(ChildProcess):
    """``ros2 run package executable [args]`` as a child process."""

    package: str
    executable: str
    args: list[str] = field(default_factory=list)
    env: dict[str, str] | None = None
    log_path: str | None = None

    @property
    def argv(self) -> list[str]:
        return ["ros2", "run", self.package, self.executable, *self.args]


@dataclass
class CommandProcess(ChildProcess):
    """Any command line (a user's node: ``python3 my_node.py``) as a child process."""

    argv: list[str]
    env: dict[str, str] | None = None
    log_path: str | None = None


def stop_together(children, grace: float = 5.0) -> list[int]:
    """Stop ``children`` side by side: each is interrupted at once, then each reaped
    (every node's stop takes ~0.1 s, most of it waiting to be acknowledged)."""
    for child in children:
        child.interrupt()
    return [child.stop(grace) for child in children]


def wait_for(condition, timeout: float, interval: float = 0.002) -> bool:
    """Poll ``condition`` until it is true or ``timeout`` seconds (monotonic) pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(interval)
    return bool(condition())


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def sigterm_as_interrupt() -> None:
    """SIGTERM (a test runner's timeout, a cluster's scheduler) stops the graphs as Ctrl-C
    does, instead of ending the process with its nodes still running."""
    signal.signal(signal.SIGTERM, _raise_interrupt)


@contextmanager
def interrupts_held():
    """Hold Ctrl-C and SIGTERM while the graph is being stopped, and raise once it is: an
    interrupt in the middle of stopping would leave processes behind."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = {sig: signal.signal(sig, lambda *_: caught.append(True))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if caught:
            raise KeyboardInterrupt
