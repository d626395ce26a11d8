"""What the recorder reads from the ROS graph, as plain functions of the graph's answers (no ROS:
the node passes its ``get_topic_names_and_types`` and ``get_publishers_info_by_topic``).

    types_from_graph(names_and_types, topics, timeout)   topic -> type, waiting (bounded)
    discoverable(name, types, recorded, own_topics)      ``all``: a topic to record
    foreign_publishers(topics, publishers_info, me)      publishers other than the recorder
"""

from __future__ import annotations

import time
from collections.abc import Callable, Container, Iterable, Sequence
from typing import Any

__all__ = ["types_from_graph", "hidden", "discoverable", "foreign_publishers"]


def types_from_graph(names_and_types: Callable[[], Iterable[tuple[str, Sequence[str]]]],
                     topics: Sequence[str], timeout: float,
                     warn: Callable[[str], None] = lambda _msg: None,
                     clock: Callable[[], float] = time.monotonic,
                     sleep: Callable[[float], None] = time.sleep,
                     poll_s: float = 0.05) -> dict[str, str]:
    """topic -> type for those of ``topics`` the graph (``names_and_types()``) lists within
    ``timeout`` s, asking every ``poll_s``; a topic of several types takes the first (``warn``);
    {} at once for no topics."""
    found: dict[str, str] = {}
    if not topics:
        return found
    deadline = clock() + timeout
    while True:
        for name, types in names_and_types():
            if name in topics and types:
                if len(types) > 1:
                    warn(f"{name}: several types {types}; recording {types[0]}")
                found[name] = types[0]
        if len(found) == len(topics) or clock() >= deadline:
            return found
        sleep(poll_s)


def hidden(topic: str) -> bool:
    """A hidden topic: a name part starting with ``_`` (``ros2 bag record -a`` leaves it out)."""
    return any(part.startswith("_") for part in topic.split("/") if part)


def discoverable(name: str, types: Sequence[str], recorded: Container[str],
                 own_topics: Container[str]) -> bool:
    """``all``: a graph topic to record: typed, not recorded yet, not hidden, not one of the
    recorder's own (its status)."""
    return bool(types) and name not in recorded and name not in own_topics and not hidden(name)


def foreign_publishers(topics: Iterable[str], publishers_info: Callable[[str], Iterable[Any]],
                       me: tuple[str, str]) -> int:
    """Publishers of ``topics`` (``publishers_info(topic)``: rclpy TopicEndpointInfo-like, with
    ``node_name`` and ``node_namespace``) not of the node ``me`` (name, namespace)."""
    return sum(1 for topic in topics for info in publishers_info(topic)
               if (info.node_name, info.node_namespace) != me)
