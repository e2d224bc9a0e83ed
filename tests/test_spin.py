"""How our nodes spin (``rclpy_internals.BatchedSpin``), against a real remote node."""
from __future__ import annotations

import threading
import time

import rclpy
from rclpy.context import Context
from rclpy.event_handler import SubscriptionEventCallbacks
from sensor_msgs.msg import JointState

from c130_fuel_sim import contract, protocol
from c130_fuel_sim.rclpy_internals import BatchedSpin


def test_a_readers_match_is_taken_and_does_not_keep_the_spin_awake(launch, domain_id):
    """DDS signals a reader's data and its match through one condition: a match nobody
    takes keeps the wait returning at once (the recorder spun a core that way)."""
    context = Context()
    rclpy.init(args=[], context=context, domain_id=domain_id)
    node = rclpy.create_node("spun", context=context)
    matches = []
    node.create_subscription(JointState, protocol.LEVELS, lambda msg: None,
                             contract.NEWEST_QOS, event_callbacks=SubscriptionEventCallbacks(
                                 matched=lambda info: matches.append(info.total_count)))
    spin = BatchedSpin(node)
    try:
        launch("c130_fuel_sim", "plant")  # the writer of /fuel/levels
        started = time.monotonic()
        wakes, deadline, until = 0, started + 20.0, None
        while time.monotonic() < (until or deadline):
            spin(0.1)  # with nothing to take, each wait runs its 0.1 s
            wakes += 1
            if matches and until is None:
                until = time.monotonic() + 1.0
        assert matches, "the match event never reached its callback"
        idle = (time.monotonic() - started) / 0.1  # the wakes of waits that run out
        assert wakes < 2 * idle + 20, \
            f"{wakes} wakes from the plant's start to a second after its match"
    finally:
        spin.shutdown()
        node.destroy_node()
        context.try_shutdown()


def test_a_triggered_guard_condition_wakes_the_spin_at_once(domain_id):
    """How a stop signal reaches a node's wait (``node_main._wake_on_stop_signals``):
    a thread triggers a guard condition while the wait runs, and the wait returns."""
    context = Context()
    rclpy.init(args=[], context=context, domain_id=domain_id)
    node = rclpy.create_node("spun", context=context)
    called = []
    guard = node.create_guard_condition(lambda: called.append(True))
    spin = BatchedSpin(node, others_every=60.0)
    try:
        spin(0.0)  # the executor's first pass, which any wait may take
        timer = threading.Timer(0.2, guard.trigger)
        timer.start()
        started = time.monotonic()
        spin(30.0)
        assert time.monotonic() - started < 15.0 and called
    finally:
        spin.shutdown()
        node.destroy_node()
        context.try_shutdown()
