"""One topic a recorder subscribes to, and its QoS switch (no ROS: subscriptions and QoS profiles
are the node's objects, only held and compared here).

rosbag2's QoS adaptation, also for publishers that appear after the subscription: when the
publishers' offers call for another durability or reliability (``calls_for_switch``), the node
makes a new subscription and ``begin_switch`` keeps the old one until the new one has matched
every publisher (``switch_over``: or after ``SWITCH_TIMEOUT_S``; then ``take_old``,
``end_switch``); meanwhile a payload both deliver is written once (``first_delivery``:
recording.SwitchDedup), so nothing is lost or doubled.
"""

from __future__ import annotations

from typing import Any

from .batch_routing import PLAIN
from .recording import SwitchDedup

__all__ = ["SWITCH_TIMEOUT_S", "RecordedTopic"]

#: The longest an old subscription is kept once its replacement exists [s wall].
SWITCH_TIMEOUT_S = 5.0


class RecordedTopic:
    """A recorded topic: name, type, route (batch_routing: PLAIN, BATCH, WINDOW, STREAM), the
    subscription and its QoS, during a QoS switch also the old subscription (two deliver),
    and the count of incompatible-QoS events."""

    __slots__ = ("name", "msgtype", "route", "sub", "qos", "old_sub", "dedup", "resub_t0",
                 "incompatible")

    def __init__(self, name: str, msgtype: str, route: str = PLAIN) -> None:
        self.name = name
        self.msgtype = msgtype
        self.route = route
        self.sub: Any = None
        self.qos: Any = None
        self.old_sub: Any = None
        #: during a switch: what both subscriptions deliver, written once
        self.dedup: SwitchDedup | None = None
        self.resub_t0 = 0.0
        self.incompatible = 0

    @staticmethod
    def calls_for_switch(want: Any, have: Any) -> bool:
        """True when the QoS ``want`` differs from ``have`` in durability or reliability."""
        return (want.durability, want.reliability) != (have.durability, have.reliability)

    def begin_switch(self, qos: Any, sub: Any, now: float) -> None:
        """``sub`` (of ``qos``) replaces the subscription, which stays until ``switch_over``."""
        self.old_sub, self.sub, self.qos = self.sub, sub, qos
        self.dedup = SwitchDedup(id(self.old_sub), id(sub))
        self.resub_t0 = now

    def switch_over(self, matched: int, publishers: int, now: float) -> bool:
        """During a switch: True once the new subscription has matched ``publishers`` (or the
        switch is older than SWITCH_TIMEOUT_S)."""
        return matched >= publishers or now - self.resub_t0 > SWITCH_TIMEOUT_S

    def take_old(self) -> Any:
        """The old subscription, no longer the topic's (for the node to destroy); then
        ``end_switch``."""
        old, self.old_sub = self.old_sub, None
        return old

    def end_switch(self) -> None:
        """The old subscription is gone: payloads still unpaired came from one subscription only,
        nothing to drop later."""
        self.dedup = None

    def first_delivery(self, sub: Any, data: bytes) -> bool:
        """False for a payload the other subscription of a switch delivered already."""
        return self.dedup is None or self.dedup.first_delivery(id(sub), data)
