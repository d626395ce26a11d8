"""The simulator's watch over the command topic's publishers: pairing and intruder warnings.

``CommandPublishers`` asks the graph (the node's ``get_publishers_info_by_topic``, duck-typed)
which writers publish on the command topic and hands them to the pure
``rrr3_sim.intruder_verdict.IntruderVerdict``: ``pair`` from the first command with this run's
session on (the one publisher then is the paired controller), ``check`` at every graph check
(``intruder_check_period``): a warning names each new intruder once, and a status goes out
(``status``, the node's). No ROS import: the node is passed in.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .intruder_verdict import IntruderVerdict, Writer

__all__ = ["CommandPublishers"]


class CommandPublishers:
    """The publishers on ``topic`` (see the module docstring); ``session`` is this run's token,
    ``status`` publishes a status message."""

    def __init__(self, node: Any, verdict: IntruderVerdict, topic: str, session: int,
                 status: Callable[[str], None]):
        self._node = node
        self._verdict = verdict
        self.topic = topic
        self._session = session
        self._status = status

    def writers(self) -> list[Writer]:
        """The writers on the command topic as the graph shows them now."""
        return [Writer(i.node_namespace, i.node_name, tuple(i.endpoint_gid))
                for i in self._node.get_publishers_info_by_topic(self.topic)]

    def pair(self) -> None:
        """From the first command with this session on: pair with the one publisher on the
        command topic (``IntruderVerdict.pair``); once paired, a graph check at once."""
        paired = self._verdict.pair(self.writers())
        if paired is None:
            return  # the graph does not name the writers yet: the next graph check pairs
        if paired:
            self._node.get_logger().info(f"paired with {paired} (session {self._session})")
        self.check()

    def check(self) -> list[str]:
        """Graph check (every intruder_check_period [s wall], not per step): the nodes publishing
        on the command topic; every one but the paired controller is an intruder
        (``IntruderVerdict.check``): a warning names it once; status and summary list it.
        Returns the new intruders."""
        verdict = self._verdict
        if verdict.needs_pairing:
            self.pair()  # calls back here once paired
            return []
        check = verdict.check(self.writers())
        if check.new:
            new = ", ".join(check.new)
            self._node.get_logger().warning(
                f"{check.writers} publishers on {self.topic}: "
                f"{', '.join(check.names)}; intruder(s) {new} (paired with "
                f"{verdict.paired or 'none: several published at the first command'}); "
                "commands without this run's session are refused")
            self._status("intruder on the command topic: " + new)
        return list(check.new)
