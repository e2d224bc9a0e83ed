"""Starting and watching a graph's processes: each role's node through ``ros2 run`` with
its params file (the user's after it) and what a replacement continues from, or a node of
the user's by its command; its log under the graph's logs (``role.log``, then
``role-N.log`` for the N-th after it); which have died, and the end of their logs; the
lines the nodes logged at level ERROR, which a user must see without opening the logs
(a node that refuses a publisher says so in its log alone, and the trial runs on).
"""
from __future__ import annotations

import re
import shlex
from pathlib import Path

from c130_bringup.experiment.conditions import Condition
from c130_bringup.graph.processes import CommandProcess, NodeProcess, param_text
from c130_bringup.graph.roles import EXECUTABLES, ROLES, GraphFailed
from c130_ftc_controllers import registry

#: A line an rclpy or rclcpp node logs at level ERROR or FATAL, in the default format
#: ``[ERROR] [1718000000.123456789] [plant]: ...``: the severity, the time, the rest.
ERROR_LINE = re.compile(r"^\[(ERROR|FATAL)\] (?:\[\d+(?:\.\d+)?\] )?(.*)$")


def log_sizes(logs: Path) -> dict[str, int]:
    """The size of every log under ``logs`` now: where the lines logged after now begin."""
    return {str(path): path.stat().st_size for path in sorted(Path(logs).rglob("*.log"))}


def error_lines(logs: Path, since: dict[str, int] | None = None) -> list[tuple[str, str]]:
    """The ERROR and FATAL lines of the logs under ``logs``, each as (its log's name
    relative to ``logs``, the line without its time: ``[ERROR] [plant]: ...``, as
    docs/troubleshooting.md quotes them), from where ``since`` (``log_sizes``) left each
    log: a graph that serves condition after condition writes one log per node."""
    found = []
    for path in sorted(Path(logs).rglob("*.log")):
        with open(path, "rb") as log:
            log.seek((since or {}).get(str(path), 0))
            text = log.read().decode(errors="replace")
        for line in text.splitlines():
            match = ERROR_LINE.match(line)
            if match:
                found.append((str(path.relative_to(logs)), f"[{match[1]}] {match[2]}"))
    return found


class Launcher:
    def __init__(self, env: dict[str, str], logs: Path, user_params: str | None = None):
        self.env, self.logs, self.user_params = env, logs, user_params
        self.nodes: dict[str, NodeProcess | CommandProcess] = {}
        self.starts: dict[str, int] = {}  # processes started per role, for their log names

    def _log(self, role: str) -> str:
        """``role.log`` for its first process, ``role-N.log`` for the N-th after it."""
        count = self.starts.get(role, 0)
        self.starts[role] = count + 1
        return str(self.logs / f"{role}{'-' + str(count) if count else ''}.log")

    def launch(self, role: str, condition: Condition, params: Path | None,
               resume: dict | None = None) -> None:
        """Start ``role``'s process for ``condition``: ours through ``ros2 run`` with its
        ``params`` file (the user's after it) and ``resume`` (what a replacement continues
        from) after both; a node of the user's by its command, in its own process group on
        the condition's domain (our parameters are not its business)."""
        command = {"controller": condition.command,
                   "diagnoser": condition.diagnoser_command,
                   "prognoser": condition.prognoser_command}.get(role, "")
        if command:
            self.nodes[role] = CommandProcess(shlex.split(command), self.env,
                                              self._log(role)).start()
            return
        leading = []
        if role != "controller":
            package, executable = EXECUTABLES[role]
        elif condition.controller in registry.BUILT_IN:
            package, executable = "c130_ftc_controllers", condition.controller
        else:  # a plugin, through the generic executable
            package, executable, leading = "c130_ftc_controllers", "controller", \
                [condition.controller]
        args = [*leading, "--ros-args"]
        for path in (params, self.user_params):
            if path:
                args += ["--params-file", str(path)]
        for name, value in (resume or {}).items():
            args += ["-p", f"{name}:={param_text(value)}"]
        self.nodes[role] = NodeProcess(package, executable, args, self.env,
                                       self._log(role)).start()

    def pid(self, role: str) -> int:
        return self.nodes[role].proc.pid

    def dead(self) -> dict[str, int]:
        return {role: code for role, node in self.nodes.items()
                if (code := node.poll()) is not None}

    def check_alive(self, roles=ROLES) -> None:
        """GraphFailed naming the first of ``roles`` that has died, with its log's last line."""
        dead = {role: code for role, code in self.dead().items() if role in roles}
        if dead:
            role, code = next(iter(dead.items()))
            raise GraphFailed(f"{role} exited with {code}: {self.tail(role, 1)}")

    def tail(self, role: str, lines: int = 5) -> str:
        """The last lines of the log of ``role``'s process."""
        return " | ".join(self.nodes[role].output().strip().splitlines()[-lines:])
