"""Waiting for a graph's new processes before a trial: each one up (writing its output),
the recorder subscribed to every topic, the live node reading the events, and the matches
on the command path made (the plant's and recorder's command readers are volatile: a
command sent before its writer and reader have both matched is lost); and whose commands
the plant is to take.
"""
from __future__ import annotations

from c130_bringup.graph.launcher import Launcher
from c130_bringup.graph.processes import wait_for
from c130_bringup.graph.roles import LINKS, OUTPUTS, node_names
from c130_bringup.graph.trial_client import TrialClient, TrialError
from c130_fuel_sim import contract, protocol
from c130_fuel_sim.writers import full_name, writers_of


class Readiness:
    def __init__(self, graph, client: TrialClient, launcher: Launcher, record: bool):
        """``graph``: what it is waiting for (its ``condition`` and ``author`` now)."""
        self.graph, self.client, self.launcher, self.record = graph, client, launcher, record
        self.starting = True
        """While the graph starts, a wait ends as soon as any of its nodes has died (the
        graph heals them all, then waits again); later, when the one it waits for has
        (the graph restarts the dead one by one)."""

    def died(self) -> bool:
        """Whether a node the graph heals has died (the live node is an observer)."""
        return bool(set(self.launcher.dead()) - {"live"})

    def _gone(self, role: str) -> bool:
        """Whether a wait for ``role`` is in vain: a wait ends at once, not at its timeout."""
        return self.launcher.nodes[role].poll() is not None or (self.starting and self.died())

    def counts(self) -> dict[str, int]:
        """Matches ever made on the command path, each as the process of its role now
        running last said (0 before it has said anything): by the plant's command reader,
        the recorder's command and decision readers, and our controller's command and
        decision writers. Counts of matches ever, not of live ones: a killed node may be
        dropped by DDS in the very moment its replacement is matched."""
        client, pid = self.client, self.launcher.pid
        links = {"plant.command": client.command_matches(pid("plant"))}
        if self.record:
            links["recorder.command"] = client.recorder_matches(protocol.VALVE_CMD,
                                                                pid("recorder"))
        if not self.graph.condition.external:
            if self.record:
                links["recorder.decisions"] = client.recorder_matches(protocol.DECISIONS,
                                                                      pid("recorder"))
            links["controller.command"], links["controller.decisions"] = \
                client.controller_matches(pid("controller"))
        return links

    def wait_links(self, role: str, before: dict[str, int]) -> None:
        """Until the command path's matches touching ``role``'s new process are made: each
        of its own counters above 0 (our new controller's writers: one match per reader of
        its topic), and each partner's above what it was ``before`` the process started.
        A reader's match can come before the writer's, whose first command would then be
        lost (the plant waited out its timeout at step 0), so both sides are waited for;
        a controller of the user's says nothing, and only the readers' side counts."""
        # the plant reads the decisions too (a command's charged compute is its decision's)
        readers = {"controller.command": 1 + self.record,
                   "controller.decisions": 1 + self.record}

        def wanted(link: str) -> int:
            if link.startswith(role + "."):
                return readers.get(link, 1)
            return before.get(link, 0) + 1

        def linked() -> bool:
            now = self.counts()
            return all(now[link] >= wanted(link) for link in LINKS.get(role, ()) if link in now)
        if not wait_for(lambda: linked() or self._gone(role), 30.0):
            raise TrialError(f"the {role} did not connect within 30 s (matches on the "
                             f"command path: {self.counts()}, before it started: {before})")

    def wait_up(self, role: str, before: set[bytes]) -> None:
        """Until the new process of ``role`` writes its output (a writer the graph did not
        list ``before`` it started): the controllers act on no step before a diagnoser's
        word on the step before, and a replacement must be there when its trial starts."""
        name = node_names(self.graph.condition).get(role, "")

        def up() -> bool:
            return any(gid not in before and (role in ("controller", "diagnoser", "prognoser")
                                              or node == full_name(name))
                       for gid, node in writers_of(self.client, OUTPUTS[role]).items())
        if not wait_for(lambda: up() or self._gone(role), 30.0):
            raise TrialError(f"the {role} did not come up (no new writer on "
                             f"{OUTPUTS[role]} within 30 s)")

    def wait_recorder(self) -> None:
        """Until the recorder's process subscribes to every topic of the contract."""
        def subscribed():
            return all(any(info.node_name == "recorder"
                           for info in self.client.get_subscriptions_info_by_topic(topic))
                       for topic in contract.TOPICS)
        if not wait_for(lambda: subscribed() or self._gone("recorder"), 30.0):
            raise TrialError("the recorder did not come up")

    def wait_live(self) -> None:
        """Until the live node reads the trial events (it knows the trial from its start)."""
        def reading():
            return any(info.node_name == "live" for info in
                       self.client.get_subscriptions_info_by_topic(protocol.TRIAL_EVENTS))
        if not wait_for(lambda: reading() or self.launcher.nodes["live"].poll() is not None,
                        30.0):
            raise TrialError("the live node did not come up")
        if self.launcher.nodes["live"].poll() is not None:
            tail = self.launcher.nodes["live"].output().strip().splitlines()[-1:] or [""]
            raise TrialError(f"the live node exited with {self.launcher.nodes['live'].poll()}: "
                             f"{tail[0]}")

    def author(self, before: set[bytes]) -> str:
        """Whose commands count: our controller, by its node's name; a node of the user's
        by the node of the command writer that appeared when it started (the writers the
        graph listed ``before`` it started excepted)."""
        condition = self.graph.condition
        if not condition.external:
            return full_name(condition.controller)
        else:
            def new_writers() -> set[str]:
                return {node for gid, node in writers_of(self.client, protocol.VALVE_CMD)
                        .items() if gid not in before}
            if not wait_for(lambda: new_writers() or self.launcher.nodes["controller"].poll()
                            is not None, 30.0):
                raise TrialError(f"the command {condition.command!r} added no writer "
                                 f"on {protocol.VALVE_CMD}")
            found = new_writers()
            if len(found) > 1:
                raise TrialError(f"more than one new writer on {protocol.VALVE_CMD} "
                                 f"({', '.join(sorted(found))}): cannot tell which is the "
                                 f"command {condition.command!r}'s")
            return found.pop() if found else self.graph.author

