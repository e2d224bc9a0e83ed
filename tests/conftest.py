"""Fixtures for tests that start real nodes: a ROS_DOMAIN_ID of the test's own, nodes
started through ``ros2 run`` and always reaped, and an in-test rclpy session."""
from __future__ import annotations

import os
import shutil
import subprocess

import pytest

from c130_bringup.graph import processes
from c130_bringup.graph.domains import claimed_domain_id
from c130_bringup.graph.processes import CommandProcess, NodeProcess, ros_args
from c130_bringup.graph.trial_client import ros_session

#: Modules whose tests go one after another in parallel runs: each starts a local Ray
#: instance, whose start-up has a deadline of its own (30 s, fixed in Ray's node.py) that
#: two starting at once on a loaded two-core machine missed.
ONE_AT_A_TIME = ("tests/test_ray.py",)


def pytest_collection_modifyitems(items):
    """In parallel (``make test``: pytest-xdist, ``--dist loadgroup``) the tests of a module
    that share one of its module-scoped fixtures (a campaign, a colcon build) go to one
    worker, so the fixture runs once, and so do those of ``ONE_AT_A_TIME``; every other
    test goes wherever a worker is free."""
    for item in items:
        module = item.nodeid.split("::")[0]
        fixtures = getattr(item, "_fixtureinfo", None)
        if module in ONE_AT_A_TIME or fixtures is not None and any(
                definitions[-1].scope in ("module", "package")
                for definitions in fixtures.name2fixturedefs.values()):
            item.add_marker(pytest.mark.xdist_group(module))


@pytest.fixture(scope="session", autouse=True)
def _graph_prerequisites():
    assert shutil.which("ros2"), "no ros2 on PATH: source ros2_ws/setup.bash"
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


@pytest.fixture
def udp_only(monkeypatch):
    """The nodes this test starts (and its own) on Fast DDS's UDP transport alone: a writer
    SIGKILLed while it used a reader's shared-memory port can leave that reader receiving
    nothing more (eProsima/Fast-DDS#5469; seen once in CI, a recorder after the diagnoser
    was killed), which a test that counts every restart cannot tell from a fault of ours.
    The graph heals that too, with a restart more (docs/robustness.md)."""
    monkeypatch.setenv("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")


@pytest.fixture
def domain_id():
    """A domain no other test or campaign, here or in a parallel run, is using."""
    with claimed_domain_id() as claimed:
        yield claimed


@pytest.fixture
def launch(domain_id, tmp_path):
    """``launch(package, executable, params=..., params_file=...)`` starts a node on the
    test's domain; every node is stopped when the test ends, pass or fail."""
    started: list[NodeProcess] = []

    env = {"ROS_DOMAIN_ID": str(domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}

    def start(package, executable, params=None, params_file=None, extra_args=()):
        node = NodeProcess(package, executable, [*extra_args, *ros_args(params, params_file)],
                           env=env, log_path=str(tmp_path / f"{executable}-{len(started)}.log"))
        started.append(node.start())
        return node

    def command(argv, extra_env=None):
        """Any command line as a node of the test's graph (a user's node)."""
        node = CommandProcess(list(argv), {**env, **(extra_env or {})},
                              str(tmp_path / f"command-{len(started)}.log"))
        started.append(node.start())
        return node

    start.command = command
    yield start
    for node in started:
        node.stop()


@pytest.fixture
def session(domain_id):
    with ros_session(domain_id) as ros:
        yield ros


@pytest.fixture
def commands():
    """``commands(argv, env=...)`` starts a command (a bringup, a campaign) in a session
    of its own, with stdout and stderr piped; each is stopped, its group with it, when
    the test ends, pass or fail."""
    started = []

    def start(argv, env=None):
        started.append(processes.start(argv, env, stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, text=True))
        return started[-1]

    yield start
    for proc in started:
        processes.stop(proc)
