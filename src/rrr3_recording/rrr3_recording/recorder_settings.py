"""The recorder's settings as one plain object (no ROS): config/recorder.yaml's entries, from the
library's keywords (``from_keywords``: None takes the file's default) or from the executable's ROS
parameters as read (``from_mapping``; recorder.parameter_settings reads them).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rrr3_common.params import load_node_settings

from .errors import RecorderError

__all__ = ["RecorderSettings"]


@dataclass(frozen=True)
class RecorderSettings:
    """What a recorder records and how (config/recorder.yaml; docs/nodes.md, "recorder").

    output_dir: the bag directory itself (as ``ros2 bag record -o``; it must not exist unless
    ``overwrite``). topics: None (every cell topic, relative names resolved against the node's
    namespace), a list of topic names (cell topics get their type from bag_io.CELL_TOPICS, any
    other its type from the ROS graph, waiting up to ``discovery_timeout`` s, then subscribed
    whenever it appears) or a mapping topic -> type ('pkg/msg/Type'); record_all: every topic of
    the graph now and later (as ``ros2 bag record -a``: hidden topics and the recorder's own
    status excluded). storage: 'mcap' or 'sqlite3'; flush_period [s wall]: at most this much
    recorded data stays in memory (MCAP chunk closed and flushed, sqlite3 committed);
    status_period [s wall]: diagnostic_msgs/DiagnosticStatus on ``recorder/status`` (0 = none).
    own_loop, exit_on_done: the executable's spin and end (false for the library's recorder).
    batches: take the per-step topics the simulator and the controller batch
    (batches.BATCHED_TOPICS) from their batch topics instead, and with ``setpoint`` also the
    trajectory's setpoint windows (``setpoint/window``: each setpoint written as a ``setpoint``
    message, once per stamp with the stream's; batches.SetpointWindows) (docs/recording.md,
    "Batches"); the bag is the same."""

    output_dir: Path
    topics: None | Sequence[str] | Mapping[str, str]
    storage: str
    overwrite: bool
    record_all: bool
    discovery_timeout: float
    flush_period: float
    status_period: float
    own_loop: bool
    exit_on_done: bool
    batches: bool

    def __post_init__(self) -> None:
        if isinstance(self.topics, (list, tuple)) and not self.topics and not self.record_all:
            raise RecorderError("recorder: the topic list is empty")

    @classmethod
    def from_mapping(cls, s: Mapping[str, Any]) -> RecorderSettings:
        """From config/recorder.yaml's names (``all`` for record_all; other keys ignored).
        RecorderError for an empty topic list without ``all``."""
        return cls(output_dir=Path(s["output_dir"]), topics=s["topics"], storage=s["storage"],
                   overwrite=bool(s["overwrite"]), record_all=bool(s["all"]),
                   discovery_timeout=float(s["discovery_timeout"]),
                   flush_period=float(s["flush_period"]),
                   status_period=float(s["status_period"]), own_loop=bool(s["own_loop"]),
                   exit_on_done=bool(s["exit_on_done"]), batches=bool(s["batches"]))

    @classmethod
    def from_keywords(cls, output_dir: str | Path | None, topics: Any, storage: str,
                      overwrite: bool, record_all: bool, discovery_timeout: float | None,
                      flush_period: float | None, status_period: float | None,
                      batches: bool | None) -> RecorderSettings:
        """The library's keywords (None: config/recorder.yaml's default; own_loop and
        exit_on_done false). RecorderError without an output_dir or for an empty topic list."""
        if output_dir is None:
            raise RecorderError("recorder: no output_dir given")
        cfg = load_node_settings("rrr3_recording", "recorder").defaults
        given = {"discovery_timeout": discovery_timeout, "flush_period": flush_period,
                 "status_period": status_period, "batches": batches}
        return cls.from_mapping({
            **{k: cfg[k] if v is None else v for k, v in given.items()},
            "output_dir": output_dir, "topics": topics, "storage": storage,
            "overwrite": overwrite, "all": record_all, "own_loop": False,
            "exit_on_done": False})
