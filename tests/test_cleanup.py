"""An interrupted test leaves no node behind: however a test that starts nodes and a
campaign ends (its command's timeout, Ctrl-C, or the runner killed outright), no c130_
process survives it. The test under test runs in a pytest of its own, with a marker in
its environment that every process it starts inherits. Children stop side by side, and a
killed one leaves no shared memory behind."""
from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import textwrap
import uuid
from pathlib import Path

import pytest

from c130_bringup.graph import processes
from c130_bringup.graph.processes import wait_for

TESTS = Path(__file__).resolve().parent
SMOKE = TESTS.parent / "src" / "c130_bringup" / "config" / "smoke.yaml"

INNER_CONFTEST = f'''
import importlib.util
spec = importlib.util.spec_from_file_location("project_fixtures", {str(TESTS / "conftest.py")!r})
fixtures = importlib.util.module_from_spec(spec)
spec.loader.exec_module(fixtures)
globals().update({{name: value for name, value in vars(fixtures).items()
                  if not name.startswith("__")}})
'''
INNER_TEST = '''
import os
from c130_bringup.graph import processes


def test_a_plant_and_a_campaign(launch, tmp_path):
    launch("c130_fuel_sim", "plant", {"autostart": False})
    processes.run(["ros2", "run", "c130_bringup", "campaign", "--config",
                   os.environ["INNER_CONFIG"], "--out", str(tmp_path / "out")],
                  float(os.environ["INNER_TIMEOUT"]))
'''


def marked(marker: str) -> list[str]:
    """Command lines of the live processes whose environment holds ``marker``."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            if marker.encode() in (proc / "environ").read_bytes():
                found.append((proc / "cmdline").read_bytes().replace(b"\0", b" ").decode())
        except (OSError, ValueError):
            continue
    return found


def nodes_of(marker: str) -> list[str]:
    return [line for line in marked(marker) if "c130_" in line and "-m pytest" not in line]


@pytest.fixture
def inner(tmp_path):
    """Start the inner pytest; returns (process, marker, where its campaign writes)."""
    (tmp_path / "inner").mkdir()
    (tmp_path / "inner" / "conftest.py").write_text(INNER_CONFTEST)
    (tmp_path / "inner" / "test_inner.py").write_text(textwrap.dedent(INNER_TEST))
    marker = f"C130_CLEANUP_{uuid.uuid4().hex}"
    started = []

    def start(timeout: float, config=SMOKE):
        env = {**os.environ, marker: "1", "INNER_TIMEOUT": str(timeout),
               "INNER_CONFIG": str(config),
               "PYTHONPATH": f"{TESTS}:{os.environ.get('PYTHONPATH', '')}"}
        proc = subprocess.Popen(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
             "--rootdir", str(tmp_path / "inner"), "-c", os.devnull,
             "--basetemp", str(tmp_path / "base"), str(tmp_path / "inner")],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        started.append(proc)
        return proc, marker, tmp_path / "base"

    yield start
    for proc in started:
        processes.stop(proc)


def campaign_running(base: Path) -> bool:
    return any(base.glob("*/out/*/bag/*.mcap"))


def campaign_nodes(marker: str, base: Path) -> list[str]:
    """The nodes of the campaign's graph (started with params files under its --out)."""
    return [line for line in nodes_of(marker) if f"{base}" in line and "/params/" in line]


def test_a_command_timeout_stops_the_campaigns_nodes(inner, tmp_path):
    """2,000 trials cannot finish within the timeout, so it comes while the graph runs,
    once the graph is up: the machine's pace decides when that is, so a run whose timeout
    came first (no node to clean up: it proves nothing) runs again with three times the
    time."""
    config = tmp_path / "endless.yaml"
    config.write_text("trials: 2000\nfaults: [1]\nconditions:\n  - {controller: all_open}\n")
    if not any(timed_out_with_its_nodes_stopped(inner, config, timeout)
               for timeout in (20.0, 60.0, 180.0)):
        pytest.fail("the graph never came up before the timeout: the test proves nothing")


def timed_out_with_its_nodes_stopped(inner, config, timeout: float) -> bool:
    """Whether the campaign's graph was up when the inner test's timeout stopped it (a
    timeout that left a node behind, or did not time out, fails)."""
    proc, marker, base = inner(timeout=timeout, config=config)
    assert wait_for(lambda: campaign_nodes(marker, base) or proc.poll() is not None,
                    timeout + 120.0)
    up = bool(campaign_nodes(marker, base))
    out, _ = proc.communicate(timeout=timeout + 180.0)
    assert proc.returncode == 1 and "TimeoutExpired" in out, out
    assert wait_for(lambda: not nodes_of(marker), 30.0), nodes_of(marker)
    return up


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_an_interrupted_or_killed_test_leaves_no_node(inner, sig):
    proc, marker, base = inner(timeout=600.0)
    assert wait_for(lambda: campaign_running(base), 120.0), "the campaign never started"
    assert nodes_of(marker), "nothing to leave behind: the test proves nothing"
    proc.send_signal(sig)  # Ctrl-C reaches pytest alone: its children have sessions of their own
    proc.communicate(timeout=120)
    assert wait_for(lambda: not nodes_of(marker), 60.0), nodes_of(marker)


#: A child that, like a node, takes a moment to stop after SIGINT; it notes each SIGINT
#: as it comes (``.got``), and at its exit how many it got, when the first came and when
#: it exits.
SLOW_STOPPER = """
import pathlib, signal, sys, time
out = pathlib.Path(sys.argv[1])
got = []
def on_sigint(*_):
    got.append(time.time())
    out.with_suffix(".got").write_text(str(len(got)))
signal.signal(signal.SIGINT, on_sigint)
out.with_suffix(".ready").write_text("")
while not got:
    time.sleep(0.01)
time.sleep(0.5)
out.write_text(f"{len(got)} {got[0]} {time.time()}")
"""


def slow_stoppers(tmp_path, count: int):
    paths = [tmp_path / f"child{i}" for i in range(count)]
    children = [processes.CommandProcess([sys.executable, "-c", SLOW_STOPPER, str(path)]
                                         ).start() for path in paths]
    assert wait_for(lambda: all(p.with_suffix(".ready").exists() for p in paths), 30.0)
    return children, paths


def test_children_stopped_together_are_all_signalled_before_any_exits(tmp_path):
    children, paths = slow_stoppers(tmp_path, 3)
    assert processes.stop_together(children) == [0, 0, 0]
    reports = [[float(x) for x in path.read_text().split()] for path in paths]
    assert max(signalled for _, signalled, _ in reports) < min(ended for _, _, ended in reports)


def test_a_child_interrupted_before_it_is_stopped_gets_one_sigint(tmp_path):
    """A second SIGINT could break a node's shutdown in the middle."""
    (child,), (path,) = slow_stoppers(tmp_path, 1)
    child.interrupt()
    assert wait_for(lambda: path.with_suffix(".got").exists(), 30.0)
    assert child.stop() == 0
    assert path.read_text().split()[0] == "1"


def held_segments() -> set[Path]:
    """Fast DDS's shared-memory segment locks in /dev/shm that a live process holds."""
    held = set()
    for lock in Path("/dev/shm").glob("fastrtps_*_el"):
        try:
            with open(lock, "ab") as stream:
                fcntl.flock(stream, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            held.add(lock)
        except OSError:  # gone meanwhile
            pass
    return held


def test_a_node_killed_by_a_signal_leaves_no_shared_memory_behind(launch):
    """A participant removes its segment when it is destroyed; a killed one cannot, and its
    0.5 MB of RAM would stay in /dev/shm for good (each run of these tests left 5)."""
    node = launch("c130_fuel_sim", "plant")

    def its_own():  # the locks the node's process has open (other runs on the machine too)
        opened = set()
        for fd in Path(f"/proc/{node.proc.pid}/fd").iterdir():
            try:
                opened.add(Path(os.readlink(fd)))
            except OSError:
                pass
        return held_segments() & opened
    assert wait_for(its_own, 30.0), "the node holds no segment"
    its_own = its_own()
    os.killpg(node.proc.pid, signal.SIGKILL)
    assert node.stop() == -signal.SIGKILL
    left = [path for lock in its_own for path in (lock, lock.with_name(lock.name[:-3]))
            if path.exists()]
    assert not left
