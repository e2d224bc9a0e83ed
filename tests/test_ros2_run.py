"""Our ``ros2 run`` resolves executables through the ament index like ros2run, and a node
it starts stops cleanly on SIGINT and SIGTERM."""
import signal

import pytest

from c130_bringup.graph import processes
from c130_bringup.graph.processes import wait_for
from graph_helpers import Publisher


def ros2(*args):
    return processes.run(["ros2", *args], 60)


def test_unknown_package_and_executable_are_named():
    result = ros2("run", "no_such_package", "plant")
    assert result.returncode == 1 and "Package 'no_such_package' not found" in result.stderr
    result = ros2("run", "c130_fuel_sim", "no_such_node")
    assert result.returncode == 1
    assert "'no_such_node' is not an executable of package 'c130_fuel_sim'" in result.stderr
    assert "fault_injector, plant" in result.stderr


def test_other_verbs_are_refused_clearly():
    result = ros2("launch", "c130_bringup", "x.launch.py")
    assert result.returncode == 2 and "verb 'launch' is not provided" in result.stderr
    assert "bag, node, param, run, topic" in result.stderr
    result = ros2("topic", "bw", "/fuel/levels")
    assert result.returncode == 2 and "verb 'topic bw' is not provided" in result.stderr


def test_ros_args_pass_through_and_the_exit_status_comes_back():
    result = ros2("run", "c130_fuel_sim", "plant", "--ros-args", "-p", "rate:=-3.0")
    assert result.returncode == 2 and "parameter 'rate'" in result.stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_node_stops_cleanly_on_a_signal(launch, session, sig):
    node = launch("c130_fuel_sim", "plant")
    probe = session.add(Publisher)
    assert wait_for(lambda: probe.sub.get_publisher_count() > 0, 20.0), "the plant never came up"
    node.proc.send_signal(sig)
    assert wait_for(lambda: node.poll() is not None, 10.0), "the node ignored the signal"
    assert node.poll() == 0 and node.output() == "", node.output()


def test_a_node_started_where_sigint_is_blocked_still_stops_on_sigint(launch, session):
    """A Ray worker's threads block SIGINT, and a blocked signal is inherited across exec:
    a node started from one sat out every SIGINT (each stop waited out its grace)."""
    before = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        node = launch("c130_fuel_sim", "plant")
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)
    probe = session.add(Publisher)
    assert wait_for(lambda: probe.sub.get_publisher_count() > 0, 20.0), "the plant never came up"
    node.proc.send_signal(signal.SIGINT)
    assert wait_for(lambda: node.poll() is not None, 4.0), "the node sat out SIGINT"
    assert node.poll() == 0
