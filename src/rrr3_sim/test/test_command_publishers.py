"""The simulator's watch over the command topic's publishers (rrr3_sim.command_publishers), with
a stand-in node: pairing with the one publisher, an intruder warned about once, with a status."""
from __future__ import annotations

from types import SimpleNamespace

from rrr3_sim.command_publishers import CommandPublishers
from rrr3_sim.intruder_verdict import IntruderVerdict


class _Node:
    def __init__(self):
        self.graph: list[SimpleNamespace] = []
        self.lines: list[tuple[str, str]] = []
        self.topics: list[str] = []

    def get_publishers_info_by_topic(self, topic: str):
        self.topics.append(topic)
        return list(self.graph)

    def get_logger(self):
        return SimpleNamespace(info=lambda t: self.lines.append(("info", t)),
                               warning=lambda t: self.lines.append(("warning", t)))


def _info(ns: str, name: str, gid: int) -> SimpleNamespace:
    return SimpleNamespace(node_namespace=ns, node_name=name, endpoint_gid=[gid])


def test_pairs_with_the_one_publisher_and_warns_once_about_an_intruder():
    node, statuses = _Node(), list[str]()
    verdict = IntruderVerdict()
    pubs = CommandPublishers(node, verdict, "/actuators/command", 7, statuses.append)
    node.graph = [_info("/", "controller", 1)]
    assert pubs.check() == [] and verdict.paired is None  # no session command yet
    assert verdict.note_session_command()
    pubs.pair()
    assert verdict.paired == "/controller"
    assert ("info", "paired with /controller (session 7)") in node.lines
    node.graph.append(_info("/", "stray", 2))
    assert pubs.check() == ["/stray"]
    kind, text = node.lines[-1]
    assert kind == "warning" and text.startswith("2 publishers on /actuators/command: ")
    assert "intruder(s) /stray (paired with /controller)" in text
    assert statuses == ["intruder on the command topic: /stray"]
    assert pubs.check() == [] and len(statuses) == 1  # named once
    assert set(node.topics) == {"/actuators/command"}


def test_a_check_before_the_pairing_pairs_first():
    node, statuses = _Node(), list[str]()
    verdict = IntruderVerdict()
    pubs = CommandPublishers(node, verdict, "/actuators/command", 3, statuses.append)
    verdict.note_session_command()
    node.graph = [_info("/", "controller", 1), _info("/", "other", 2)]
    assert pubs.check() == []  # pairs (several writers: none paired), then checks
    assert verdict.paired == ""
    assert verdict.intruders == ["/controller", "/other"] and len(statuses) == 1
