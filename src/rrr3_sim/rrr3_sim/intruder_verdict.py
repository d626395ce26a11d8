"""Who publishes on the command topic: the paired controller and the intruders (pure core).

rclpy's message info names no publisher, so the simulator asks the graph. The node hands this
core the command topic's writers as the graph shows them (``Writer``: node namespace, node name,
endpoint gid), at two moments:

* ``pair`` once the first command of this run's session came (``note_session_command``): the
  one writer on the topic then is the paired controller; several writers: none is (which one
  echoes the session is unknown), all are suspects. A graph that shows no named writer yet, or a
  nameless one (``UNKNOWN_NODE``: across processes the first command can come before its node's
  graph information), leaves the pairing to a later call, at most ``unnamed_checks`` times for a
  nameless writer.
* ``check`` every graph check (``intruder_check_period``, never per step): ``command_publishers``
  becomes the sorted names on the topic; every one but the paired controller (or a second writer
  under its name) is an intruder. ``intruders`` only grows, in order of discovery; ``check``
  returns the new ones (the node warns once about each).

A writer without a name gets its verdict once named; if it stays nameless for ``unnamed_checks``
checks it is judged as it is (``_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_``). Such a reported
writer is followed by its endpoint gid: once it has its name, the placeholder leaves
``intruders`` (the name gets its own verdict: a new intruder, one already listed, or the paired
controller itself); one that leaves the graph without a name stays listed as it was.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

__all__ = ["Writer", "Check", "IntruderVerdict", "UNKNOWN_NODE", "UNNAMED_CHECKS"]

#: rmw's name of an endpoint whose node is not known (yet)
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
#: Graph checks a publisher may stay without a node name before it is reported as it is.
UNNAMED_CHECKS = 3


class Writer(NamedTuple):
    """A writer on the command topic as the graph shows it."""

    node_namespace: str
    node_name: str
    gid: tuple[int, ...]

    @property
    def name(self) -> str:
        """The node's fully qualified name ('/ns/name', '/name')."""
        return self.node_namespace.rstrip("/") + "/" + self.node_name

    @property
    def named(self) -> bool:
        """Whether the graph knows the writer's node."""
        return UNKNOWN_NODE not in self.node_name


@dataclass(frozen=True)
class Check:
    """The result of a graph check: ``new`` intruders (empty: nothing to report), the writers'
    ``names`` as judged (in the graph's order; nameless ones left out while they may still get a
    name) and ``writers``, how many the graph showed."""

    new: tuple[str, ...]
    names: tuple[str, ...]
    writers: int


class IntruderVerdict:
    """The pairing and the intruders of one run (module docstring).

    Attributes: ``command_publishers`` (sorted names at the last check), ``intruders`` (in order
    of discovery), ``paired`` (None before the pairing; '' when several writers were there at the
    first command; else the paired controller's name), ``session_seen`` (a command of this
    session came).
    """

    def __init__(self, unnamed_checks: int = UNNAMED_CHECKS):
        self.unnamed_checks = int(unnamed_checks)
        self.command_publishers: list[str] = []
        self.intruders: list[str] = []
        self.paired: str | None = None
        self.session_seen = False
        self._unnamed_in_a_row = 0
        #: endpoint gids of writers reported without a name
        self._nameless_reported: set[tuple[int, ...]] = set()

    def note_session_command(self) -> bool:
        """A command of this session answered the current sample; True the first time (pair
        now)."""
        first = not self.session_seen
        self.session_seen = True
        return first

    @property
    def needs_pairing(self) -> bool:
        """A command of this session came but the pairing is not made yet (``pair`` first)."""
        return self.paired is None and self.session_seen

    def pair(self, writers: Sequence[Writer]) -> str | None:
        """Pair with the one writer on the topic; returns ``paired`` ('' for several) once made,
        None while the graph does not show the writers' names yet (call again later). Once made,
        a ``check`` is due (with the graph of that moment)."""
        names = sorted({w.name for w in writers if w.named})
        unnamed = (any(not w.named for w in writers)
                   and self._unnamed_in_a_row < self.unnamed_checks)
        if not names or unnamed:
            if unnamed:
                self._unnamed_in_a_row += 1
            return None
        self.paired = names[0] if len(names) == 1 and len(writers) == 1 else ""
        return self.paired

    def check(self, writers: Sequence[Writer]) -> Check:
        """A graph check with the writers on the topic now (module docstring). Before the
        pairing only ``command_publishers`` is updated (no verdict yet)."""
        named = {w.gid for w in writers if w.named}
        names = [w.name for w in writers]
        unnamed = [n for n in names if UNKNOWN_NODE in n]
        self._unnamed_in_a_row = self._unnamed_in_a_row + 1 if unnamed else 0
        if unnamed and self._unnamed_in_a_row < self.unnamed_checks:
            names = [n for n in names if UNKNOWN_NODE not in n]
        self.command_publishers = sorted(set(names))
        if self.paired is None:
            return Check((), tuple(names), len(writers))
        if self._nameless_reported & named:  # reported nameless writers that now have a name
            self._nameless_reported -= named
            if not self._nameless_reported:
                self.intruders = [n for n in self.intruders if UNKNOWN_NODE not in n]
        if self.paired:  # anyone else, or a second writer under the paired name
            suspects = [n for n in self.command_publishers
                        if n != self.paired or names.count(n) > 1]
        else:  # several writers at the pairing: which one echoes the session is unknown
            suspects = self.command_publishers if len(names) > 1 else []
        if any(UNKNOWN_NODE in n for n in suspects):
            self._nameless_reported |= {w.gid for w in writers if not w.named}
        new = [n for n in suspects if n not in self.intruders]
        self.intruders += new
        return Check(tuple(new), tuple(names), len(writers))
