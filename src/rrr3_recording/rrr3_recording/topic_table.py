"""The recorder's table of topics and subscriptions (no ROS: the subscriptions are the node's
objects, held here; the node makes and destroys them).

``TopicTable`` keeps the recorded topics (``recorded_topic.RecordedTopic`` by full name, also a
topic remembered as not recordable: no subscription), the named topics still waiting for the
graph to tell their type (``pending``), the subscriptions recording now (two for a topic during
a QoS switch), each topic's current subscription and the QoS it was subscribed with.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from .recorded_topic import RecordedTopic

__all__ = ["TopicTable"]


class TopicTable:
    """Recorded topics, pending topics, subscriptions (module docstring)."""

    def __init__(self) -> None:
        self.records: dict[str, RecordedTopic] = {}
        #: named topics whose type the graph has not told yet
        self.pending: list[str] = []
        #: the QoS each topic is subscribed with (topic -> the node's QoS profile)
        self.qos: dict[str, Any] = {}
        self._subs: list[Any] = []
        self._sub_of: dict[str, Any] = {}

    def __contains__(self, topic: object) -> bool:
        return topic in self.records

    def __iter__(self) -> Iterator[str]:
        return iter(self.records)

    def __len__(self) -> int:
        return len(self.records)

    def __getitem__(self, topic: str) -> RecordedTopic:
        return self.records[topic]

    def get(self, topic: str) -> RecordedTopic | None:
        """The record of ``topic``, or None."""
        return self.records.get(topic)

    def add(self, rec: RecordedTopic) -> RecordedTopic:
        """Keep ``rec`` (a topic recorded, or remembered as not recordable)."""
        self.records[rec.name] = rec
        return rec

    def subscribed(self, rec: RecordedTopic, sub: Any, qos: Any) -> None:
        """``sub`` (made with ``qos``) is now the subscription of ``rec``'s topic and records."""
        self.qos[rec.name] = qos
        self._subs.append(sub)
        self._sub_of[rec.name] = sub

    def unsubscribed(self, sub: Any) -> None:
        """``sub`` no longer records (destroyed by the node)."""
        if sub in self._subs:
            self._subs.remove(sub)

    def take_subscriptions(self) -> list[Any]:
        """Every recording subscription, no longer recording (for the node to destroy)."""
        subs, self._subs = self._subs, []
        return subs

    def subscriptions(self) -> list[Any]:
        """The subscriptions recording now (a copy)."""
        return list(self._subs)

    def subscription_of(self, topic: str) -> Any:
        """The current subscription of ``topic`` (None if it has none)."""
        return self._sub_of.get(topic)

    def types(self) -> dict[str, str]:
        """Subscribed topics -> type."""
        return {t: r.msgtype for t, r in self.records.items() if r.sub is not None}

    def waiting(self) -> list[str]:
        """The recorded and the pending topics (whose publishers end the run)."""
        return [*self.records, *self.pending]
