"""The base of every node of ours: its publishers and subscriptions on the contract's
topics accept the standard QoS overrides (history, depth, reliability), as users of any
node expect; a transient-local reader says in one line which volatile publisher it
refuses; and the node delivers what it has published before it goes.
"""
from __future__ import annotations

import time

from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.qos_overriding_options import QoSOverridingOptions

from . import protocol

#: How long in all a stopping node waits for its reliable readers to acknowledge what it
#: sent (a reader that died unseen would otherwise hold it up to each publisher's wait).
DELIVERY_GRACE_S = 1.0


class ContractNode(Node):
    """A node whose publishers and subscriptions on the contract's topics accept the
    standard QoS overrides (history, depth, reliability), as users of any node expect, and
    that delivers what it has published before it goes."""

    def destroy_node(self):
        """Wait (briefly) until every matched reliable reader has acknowledged our samples:
        a controller stopped right after a trial's last step otherwise took its last
        decision with it, before the recorder had it (seen in CI)."""
        deadline = time.monotonic() + DELIVERY_GRACE_S
        for publisher in list(self.publishers):
            left = deadline - time.monotonic()
            if left <= 0:
                break
            try:
                publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
            except Exception:  # a context already torn down: nothing more can be sent
                break
        return super().destroy_node()

    def create_publisher(self, msg_type, topic, *args, **kwargs):
        return super().create_publisher(msg_type, topic, *args, **_overridable(topic, kwargs))

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        if (topic in protocol.CONTRACT_TOPICS and isinstance(qos_profile, QoSProfile)
                and qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL):
            kwargs.setdefault("event_callbacks", SubscriptionEventCallbacks(
                incompatible_qos=lambda _: self._refused_publishers(topic)))
        return super().create_subscription(msg_type, topic, callback, qos_profile,
                                           **_overridable(topic, kwargs))

    def _refused_publishers(self, topic: str, tries: int = 10) -> None:
        """One clear line naming who is refused: this reader needs what was published
        before it joined (transient local), which a volatile publisher does not keep. The
        publisher's node name may reach the graph a moment after the refusal: look again."""
        offenders = sorted({f"{p.node_namespace.rstrip('/')}/{p.node_name}"
                            for p in self.get_publishers_info_by_topic(topic)
                            if p.qos_profile.durability == DurabilityPolicy.VOLATILE
                            and not p.node_name.startswith("_NODE_NAME_UNKNOWN")})
        if not offenders and tries > 0:
            def again() -> None:
                self.destroy_timer(timer)
                self._refused_publishers(topic, tries - 1)
            timer = self.create_timer(0.3, again)
            return
        self.get_logger().error(
            f"{topic}: refused the volatile publisher of {', '.join(offenders) or 'a node'}; "
            "this node reads the topic transient local, to get what was published before it "
            "joined: publish it with durability transient_local (contract.py)")


def _overridable(topic: str, kwargs: dict) -> dict:
    if topic in protocol.CONTRACT_TOPICS:  # not rclpy's own (/rosout, /parameter_events)
        kwargs.setdefault("qos_overriding_options", QoSOverridingOptions.with_default_policies())
    return kwargs
