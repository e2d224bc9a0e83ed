"""The verbs of our ``ros2`` stand-in besides ``run`` (``tools/ros2`` handles that one
itself, with no import of this package): ``topic``, ``node``, ``param`` and ``bag``, with
ros2cli's flags, output, error words and exit codes where this project can have them.

Each command lives in a module of its own, imported only when it is the one asked for
(``bag info`` never imports rclpy). A verb returns None (exit 0), an exit code, or a
sentence, which goes to stderr with exit code 1, as ros2cli's verbs do. Output read by a
command that stops reading (``ros2 topic echo ... | head``) ends the verb quietly.
"""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from collections.abc import Callable
from dataclasses import dataclass

#: Every command this ros2 has, with ros2cli's own one-line descriptions.
COMMANDS = {
    "bag": "Various rosbag related sub-commands",
    "node": "Various node related sub-commands",
    "param": "Various param related sub-commands",
    "run": "Run a package specific executable",
    "topic": "Various topic related sub-commands",
}
#: What each command's ``--help`` says first, in a sentence.
DESCRIPTIONS = {
    "bag": "Print what a bag holds (info) or play it back on its topics (play).",
    "node": "List the nodes of the ROS graph, or show what one of them publishes, "
            "subscribes to and serves.",
    "param": "List, get, set and describe the parameters of a running node.",
    "topic": "List the topics of the ROS graph, echo one, publish on one, or measure its "
             "rate or endpoints.",
}
USAGE_EXIT = 2
HINT = "Call `ros2 <command> -h` for more detailed usage."


def not_provided(what: str, provided, instead: str = "") -> str:
    """The refusal of a verb we do not have, naming the ones we have and, where the
    project has its own way to do what the verb does, that way."""
    return (f"ros2: the verb '{what}' is not provided here: this project's ros2 has "
            f"{', '.join(sorted(provided))} (install ros2cli for the others)"
            + (f"; {instead}" if instead else ""))


def top_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ros2", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="ros2 is an extensible command-line tool for ROS 2 (this project's "
        "stand-in for ros2cli, which is not installable here: the commands below).",
        epilog="Commands:\n" + "".join(f"  {name:<9} {text}\n" for name, text in
                                        COMMANDS.items()) + f"\n  {HINT}")
    parser.add_argument("--use-python-default-buffering", action="store_true",
                        help="do not force line buffering in stdout")
    parser.add_argument("command", nargs="?", metavar="command", help=HINT)
    return parser


def main(argv=None) -> int:
    """The command's exit code; SIGPIPE's number when what reads its output has gone (as
    ``yes | head`` ends: quietly, and not 0, though nothing went wrong in the verb)."""
    try:
        return _main(argv)
    except BrokenPipeError:
        # Python flushes stdout at exit, which would raise again: what is left goes nowhere
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return int(signal.SIGPIPE)


def _main(argv) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    buffering_default = argv[:1] == ["--use-python-default-buffering"]
    if buffering_default:
        argv = argv[1:]
    if not argv or argv[0].startswith("-"):
        top_parser().parse_args(argv)  # --help prints and exits 0; a wrong flag exits 2
        top_parser().print_help()
        return 0
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS or command == "run":  # run: tools/ros2 execs it itself
        print(not_provided(command, COMMANDS), file=sys.stderr)
        return USAGE_EXIT
    if not buffering_default:
        sys.stdout.reconfigure(line_buffering=True)  # as ros2cli: a pipe sees each line
    module = importlib.import_module(f"{__name__}.{command}")
    verbs = module.VERBS
    if rest and not rest[0].startswith("-") and rest[0] not in verbs:
        print(not_provided(f"{command} {rest[0]}", [f"{command} {v}" for v in verbs],
                           getattr(module, "INSTEAD", {}).get(rest[0], "")), file=sys.stderr)
        return USAGE_EXIT
    parser = argparse.ArgumentParser(prog=f"ros2 {command}", description=DESCRIPTIONS[command])
    sub = parser.add_subparsers(dest="verb", metavar="Commands", title=f"Call `ros2 "
                                f"{command} <command> -h` for more detailed usage.")
    for name, verb in verbs.items():  # only the chosen verb's arguments: imports stay lean
        verb_parser = sub.add_parser(name, help=verb.help, description=f"{verb.help}.")
        if rest[:1] == [name]:
            verb.add_arguments(verb_parser)
    args = parser.parse_args(rest)
    if args.verb is None:
        parser.print_help()
        return 0
    return run_verb(verbs[args.verb].main, args)


@dataclass(frozen=True)
class Verb:
    """One verb of a command: its one-line help, its arguments, and what it does (its
    ``main(args)`` returns None, an exit code or a sentence for stderr)."""

    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    main: Callable[[argparse.Namespace], object]


def run_verb(verb, args) -> int:
    """ros2cli's conventions: a returned sentence goes to stderr with exit code 1; Ctrl-C
    ends quietly with SIGINT's number, an external shutdown with SIGTERM's."""
    try:
        rc = verb(args)
    except KeyboardInterrupt:
        return int(signal.SIGINT)
    except RuntimeError as err:
        rc = str(err)
    except Exception as err:  # rclpy's ExternalShutdownException, without importing rclpy
        if type(err).__name__ != "ExternalShutdownException":
            raise
        return int(signal.SIGTERM)
    if isinstance(rc, str):
        print(rc, file=sys.stderr)
        return 1
    return int(rc or 0)
