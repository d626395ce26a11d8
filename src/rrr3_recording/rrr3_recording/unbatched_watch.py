"""The warning of a recorder with ``batches`` when nothing batches (no ROS).

A simulator without ``record_batch_steps`` (a controller without ``status_batch_samples``)
publishes its per-step topics but no batch topic: a recorder with ``batches`` then writes none of
their messages. ``UnbatchedWatch.check`` (on each graph poll) says so once per batch topic, after
``grace_s`` of its per-step topics having a publisher while it has none (discovery can show a
node's writers one by one); a batch topic seen with a publisher, or not recorded, is no longer
watched.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Container, Mapping, Sequence

__all__ = ["UnbatchedWatch"]


class UnbatchedWatch:
    """carried: batch topic -> the per-step topics it carries; grace_s [s]; clock: the
    monotonic clock of the grace [s]."""

    def __init__(self, carried: Mapping[str, Sequence[str]], grace_s: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._carried = {t: list(v) for t, v in carried.items()}
        self._waiting = set(self._carried)
        self._since: dict[str, float] = {}
        self.grace_s = float(grace_s)
        self._clock = clock

    @property
    def watching(self) -> bool:
        """True while a batch topic is still watched."""
        return bool(self._waiting)

    def check(self, recorded: Container[str], publishers: Callable[[str], int]) -> list[str]:
        """The warnings due now (each batch topic warned at most once); recorded: the subscribed
        topics; publishers(topic): how many publishers the graph lists."""
        out = []
        for batch_topic in sorted(self._waiting):
            if batch_topic not in recorded or publishers(batch_topic):
                self._waiting.discard(batch_topic)
                continue
            live = [t for t in self._carried[batch_topic] if publishers(t)]
            if not live:
                continue
            since = self._since.setdefault(batch_topic, self._clock())
            if self._clock() - since >= self.grace_s:
                self._waiting.discard(batch_topic)
                out.append(
                    f"batches: {', '.join(live)} have publishers but {batch_topic} has none: "
                    "their messages are taken from the batches only (give the simulator "
                    "record_batch_steps, the controller status_batch_samples, or record "
                    "without batches)")
        return out
