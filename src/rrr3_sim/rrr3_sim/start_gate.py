"""Before the first step: who must be there, who is missing, how long to wait (pure core).

Both timings start only when (each checked on the graph the node shows this core through a
``Graph``):

* the sample topic (``actuators/state``) has a matched subscriber (the controller), and with
  ``start_after_clock_subscriber`` the ``clock`` topic too; with ``required_subscribers`` the
  sample topic needs a subscriber besides them (they record: a recorder subscribes to the samples
  too, and a run started on its subscription alone re-sent sample 0 until the controller came,
  each copy recorded and answered);
* every node of ``required_subscribers`` subscribes to every topic of the node's data writers
  and DDS has matched every (QoS-compatible) subscriber the graph shows (a subscriber in the
  graph is not yet one that receives);
* every node of ``required_clock_subscribers`` subscribes to ``clock``.

A required name is 'name' (a node of that name in any namespace) or '/namespace/name' (exactly):
``subscriber_matches``. ``decide`` turns the blockers into: start; wait (with a line to log,
when required names are set); or give up after ``start_wait_timeout`` (0: ``command_timeout``)
[s wall] since the node was made, with the stop message naming who is missing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

from .errors import SimError

__all__ = ["Subscriber", "Graph", "StartDecision", "StartGate", "node_names",
           "subscriber_matches"]


def node_names(settings: Mapping[str, Any], key: str) -> tuple[str, ...]:
    """The node names of the string-array setting ``key`` ('name' or '/namespace/name');
    SimError for one that is neither."""
    names = tuple(str(n) for n in settings[key])
    bad = [n for n in names if not n or n.endswith("/") or (not n.startswith("/") and "/" in n)]
    if bad:
        raise SimError(f"{key}: {bad!r} are not node names ('name' or '/namespace/name')")
    return names


def subscriber_matches(required: str, node_namespace: str, node_name: str) -> bool:
    """Whether the node ``node_namespace``/``node_name`` is the ``required`` one: '/ns/name' (or
    '/name') exactly, a plain 'name' in any namespace."""
    if required.startswith("/"):
        return required == node_namespace.rstrip("/") + "/" + node_name
    return required == node_name


class Subscriber(NamedTuple):
    """A subscription the graph shows on a topic; ``matchable``: its QoS lets the node's
    writers match it (a transient-local reader never matches a volatile writer)."""

    node_namespace: str
    node_name: str
    matchable: bool


class Graph(Protocol):
    """The node's graph as this core reads it, for one of the node's writers ``w``."""

    def topic(self, w: Any) -> str:
        """The writer's topic name."""

    def matched(self, w: Any) -> int:
        """How many subscriptions DDS has matched with the writer."""

    def subscribers(self, w: Any) -> Sequence[Subscriber]:
        """The subscriptions the graph shows on the writer's topic."""


@dataclass(frozen=True)
class StartDecision:
    """``start``: the first step may run; else ``stop`` (the message: give up) or, while
    waiting, ``waiting`` (a line to log, throttled, when required names are set) or neither."""

    start: bool
    stop: str | None = None
    waiting: str | None = None


class StartGate:
    """The start conditions of one simulator (module docstring).

    timing: the run's timing (named in the stop message); required, required_clock: node names
    (``node_names``); after_clock_subscriber: wait for any ``clock`` subscriber too;
    start_wait_timeout, command_timeout [s wall]: the wait's bound is the first when > 0.
    """

    def __init__(self, timing: str, required: Sequence[str], required_clock: Sequence[str],
                 after_clock_subscriber: bool, start_wait_timeout: float, command_timeout: float):
        self.timing = timing
        self.required = tuple(required)
        self.required_clock = tuple(required_clock)
        self.after_clock_subscriber = bool(after_clock_subscriber)
        self.bound, self.bound_name = float(start_wait_timeout), "start_wait_timeout"
        if self.bound <= 0.0:
            self.bound, self.bound_name = float(command_timeout), "command_timeout"

    def missing(self, graph: Graph, writers: Sequence[Any], required: Sequence[str],
                counts: bool = True) -> list[str]:
        """What keeps the nodes ``required`` from being met on the topics of ``writers``: one
        'name on topic' per required node the graph does not show subscribed to a topic, and
        (with ``counts``) 'topic: n of m subscribers matched' while DDS has not yet matched
        every matchable subscriber the graph shows. [] when all are there."""
        out: list[str] = []
        if not required:
            return out
        for w in writers:
            topic = graph.topic(w)
            subs = graph.subscribers(w)
            out += [f"{r} on {topic}" for r in required
                    if not any(subscriber_matches(r, s.node_namespace, s.node_name)
                               for s in subs)]
            need = sum(1 for s in subs if s.matchable)
            have = graph.matched(w)
            if counts and have < need:
                out.append(f"{topic}: {have} of {need} subscribers matched")
        return out

    def answerers(self, graph: Graph, state: Any) -> list[Subscriber]:
        """The matchable subscribers of the sample writer ``state`` the graph shows that are not
        ``required_subscribers`` (the controller)."""
        return [s for s in graph.subscribers(state) if s.matchable and not any(
            subscriber_matches(r, s.node_namespace, s.node_name) for r in self.required)]

    def blockers(self, graph: Graph, state: Any, clock: Any, writers: Sequence[Any]) -> list[str]:
        """Why the first step may not run yet ([] = it may): ``state`` and ``clock`` are the
        sample and clock writers, ``writers`` every data writer (required_subscribers')."""
        why = []
        if graph.matched(state) == 0:
            why.append(f"nothing subscribes to {graph.topic(state)}")
        elif self.required and not self.answerers(graph, state):
            why.append(f"nothing but required_subscribers {', '.join(self.required)} subscribes "
                       f"to {graph.topic(state)} (no controller)")
        if self.after_clock_subscriber and graph.matched(clock) == 0:
            why.append(f"nothing subscribes to {graph.topic(clock)}")
        missing = self.missing(graph, writers, self.required)
        if missing:
            why.append("required_subscribers " + ", ".join(missing))
        # clock's 'n of m subscribers matched' is already among required_subscribers' lines
        missing = self.missing(graph, (clock,), self.required_clock, counts=not self.required)
        if missing:
            why.append("required_clock_subscribers " + ", ".join(missing))
        return why

    def decide(self, waited: float, blockers: Sequence[str]) -> StartDecision:
        """The decision after ``waited`` [s wall] since the node was made (module docstring)."""
        if not blockers:
            return StartDecision(True)
        why = "; ".join(blockers)
        if waited >= self.bound:
            return StartDecision(False, stop=(
                f"{self.timing}: not started, so no command for step 0, within "
                f"{self.bound_name} = {self.bound:g} s ({why}): is the controller running (and "
                "every required subscriber), on this domain and namespace? Stopping."))
        if self.required or self.required_clock:
            return StartDecision(False, waiting=f"waiting {waited:.1f} s to start: {why}")
        return StartDecision(False)
