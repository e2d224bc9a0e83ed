"""The body of every executable's ``main``: build the node (a bad parameter is one line
on stderr and exit code 2), spin it batched, and on Ctrl-C or SIGTERM stop it without a
traceback, at once; ``--help`` prints what the node does and its parameters.
"""
from __future__ import annotations

import atexit
import os
import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn, TypeVar

import rclpy
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from . import helptext
from .node_parameters import check_qos_overrides
from .parameters import Param, ParameterError
from .rclpy_internals import BatchedSpin

N = TypeVar("N", bound=Node)


def build_node(make_node: Callable[[], N], name: str) -> N:
    """``make_node()``, or, on a ParameterError, its sentence on stderr and exit code 2."""
    try:
        node = make_node()
        check_qos_overrides(node)
        return node
    except ParameterError as err:
        print(f"[{name}] {err}", file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(2)


def run_node(make_node: Callable[[], N], name: str, args=None,
             before_stop: Callable[[N, BatchedSpin], None] | None = None,
             batch_every: float = 0.0, *, about: str = "",
             table: tuple[Param, ...] = ()) -> None:
    """The body of every executable's ``main``: build, spin, and on Ctrl-C or SIGTERM stop
    without a traceback, after ``before_stop(node, spin)`` (the recorder takes what DDS
    has delivered) and after delivering what was published; a ParameterError exits 2 with
    its sentence. ``-h``/``--help`` (outside ``--ros-args``) prints ``about`` and the
    parameter ``table`` and exits 0 instead of starting the node.

    The stop signals only set a flag: rclpy's own handlers would shut the context down at
    once, and a publisher of a dead context can no longer wait for its readers'
    acknowledgements (``ContractNode.destroy_node``).

    Once the node is gone and the context shut down the process ends at once
    (``_end_process``)."""
    exit_if_help(args, about, table)
    stop = []
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    node = build_node(make_node, name)
    _wake_on_stop_signals(node)
    spin = BatchedSpin(node, batch_every=batch_every)
    try:
        while not stop:
            spin(0.1)
        if before_stop is not None:
            before_stop(node, spin)
    finally:
        spin.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    _end_process()


def exit_if_help(args, about: str, table: tuple[Param, ...]) -> None:
    """``--help`` among the arguments that are not ROS's: what the node does and its
    parameters on stdout, exit 0 (rclpy would ignore the flag and start the node). The
    usage names the executable as ``ros2 run`` finds it (``<prefix>/lib/<pkg>/<exe>``),
    with the arguments it was given (the generic controller's NAME)."""
    argv = list(sys.argv if args is None else args)
    given = remove_ros_args(argv)[1:]
    if not {"-h", "--help"} & set(given):
        return
    exe = Path(argv[0]) if argv else Path("node")
    prog = " ".join([f"ros2 run {exe.parent.name} {exe.name}" if exe.parent.name else exe.name,
                     *(arg for arg in given if not arg.startswith("-"))])
    print(helptext.node_help(prog, about, table), end="")
    sys.exit(0)


def _wake_on_stop_signals(node: Node) -> None:
    """A stop signal wakes the node's wait at once. Its Python handler runs only when the
    wait returns, up to its timeout (0.1 s) later, and every stop (a graph's shutdown, a
    change of controller) waited for that: the signal's byte on the wakeup fd is relayed
    by a thread to a guard condition in the wait."""
    woken, wake = os.pipe()
    os.set_blocking(wake, False)
    signal.set_wakeup_fd(wake)
    guard = node.create_guard_condition(lambda: None)

    def relay() -> None:
        while os.read(woken, 1):
            try:
                guard.trigger()
            except InvalidHandle:  # the node is gone: nothing left to wake
                return
    threading.Thread(target=relay, name="stop_signals", daemon=True).start()


def _end_process() -> NoReturn:
    """Exit 0 without the interpreter's teardown. Python's freeing of every module and
    the middleware libraries' static destructors (one sleeps 100 ms) took 0.2-0.3 s
    after a node had stopped, which every stop waited for: a graph's shutdown, a change
    of controller. What a teardown would do that matters is done: the node destroyed,
    the context (and its log files) shut down; exit handlers run and stdio is flushed."""
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
