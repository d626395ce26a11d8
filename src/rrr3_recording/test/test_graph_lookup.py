"""rrr3_recording.graph_lookup without ROS: types read from the graph's answers within a bounded
wait (several types: the first, warned), the ``all`` filter, publishers other than the
recorder's own."""
from __future__ import annotations

from types import SimpleNamespace

from rrr3_recording.graph_lookup import (
    discoverable,
    foreign_publishers,
    hidden,
    types_from_graph,
)


def test_types_from_the_graph_within_the_timeout():
    now = [0.0]
    answers = [[], [("/a", ["pkg/msg/A"])], [("/a", ["pkg/msg/A"]),
                                             ("/b", ["pkg/msg/B", "pkg/msg/C"])]]
    asked = []

    def names_and_types():
        asked.append(1)
        return answers[min(len(asked) - 1, 2)]

    warned: list[str] = []
    found = types_from_graph(names_and_types, ["/a", "/b"], 1.0, warned.append,
                             clock=lambda: now[0],
                             sleep=lambda s: now.__setitem__(0, now[0] + s))
    assert found == {"/a": "pkg/msg/A", "/b": "pkg/msg/B"} and len(asked) == 3
    assert warned == ["/b: several types ['pkg/msg/B', 'pkg/msg/C']; recording pkg/msg/B"]
    # bounded: a topic never listed ends the wait at the timeout with what was found
    now[0], asked[:] = 0.0, []
    assert types_from_graph(lambda: [("/a", ["pkg/msg/A"])], ["/a", "/never"], 0.2,
                            clock=lambda: now[0],
                            sleep=lambda s: now.__setitem__(0, now[0] + s)) == {"/a": "pkg/msg/A"}
    assert now[0] >= 0.2
    # nothing to ask: the graph is not asked
    def refuse() -> list[tuple[str, list[str]]]:
        raise AssertionError("the graph was asked")

    assert types_from_graph(refuse, [], 5.0) == {}


def test_what_all_records():
    assert hidden("/_private/x") and hidden("/ns/_x") and not hidden("/ns/x")
    assert discoverable("/rosout", ["rcl_interfaces/msg/Log"], set(), {"/recorder/status"})
    assert not discoverable("/rosout", [], set(), set())
    assert not discoverable("/rosout", ["t"], {"/rosout"}, set())
    assert not discoverable("/recorder/status", ["t"], set(), {"/recorder/status"})
    assert not discoverable("/_hidden", ["t"], set(), set())


def test_publishers_other_than_the_recorders_own():
    infos = {"/clock": [SimpleNamespace(node_name="simulator", node_namespace="/"),
                        SimpleNamespace(node_name="recorder", node_namespace="/")],
             "/rosout": [SimpleNamespace(node_name="recorder", node_namespace="/"),
                         SimpleNamespace(node_name="recorder", node_namespace="/cell2")]}
    assert foreign_publishers(["/clock", "/rosout", "/none"], lambda t: infos.get(t, []),
                              ("recorder", "/")) == 2
