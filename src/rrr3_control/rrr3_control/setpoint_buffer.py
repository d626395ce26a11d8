"""Pairing of sensor samples with the setpoints of the same stamp, and the stale-setpoint states.

The controller answers sample k (stamp t_k) with the control law on the setpoint stamped t_k,
whatever the order in which the two arrive. ``SetpointBuffer`` holds the setpoints not yet used
(keyed by stamp, oldest dropped beyond ``capacity``) and at most one sample waiting for its
setpoint. It decides, and the node only acts (publish, arm or cancel its wall-clock timer, log):

* a setpoint that completes the waiting sample -> a ``Pairing`` to answer now;
* a sample whose setpoint is here -> ``PROCESS`` with it; a sample without one -> ``WAIT`` (the
  node arms its timer; ``expire()`` when it fires turns the wait into a stale answer); while the
  stream is stale, samples without setpoint are answered at once (``PROCESS`` with no setpoint:
  the controller holds the last one) until a setpoint of a sample's stamp arrives again;
* a sample of the step answered last -> ``ANSWER_AGAIN`` (a re-sent sample gets the same command
  without running the law twice); an older step, or the waiting step again -> ``IGNORE``;
  a newer sample while one waits (realtime) supersedes it.

Keys are integers (the node uses the stamp in microseconds). Setpoints older than the last
answered sample are dropped (they can never be used). Pure Python: no ROS; each operation costs
O(log n) in the number of buffered setpoints (a heap of keys beside the dict).
"""

from __future__ import annotations

import enum
import heapq
from dataclasses import dataclass
from typing import Any

from .errors import ControlConfigError

__all__ = ["Action", "Pairing", "Decision", "SetpointBuffer"]


class Action(enum.Enum):
    """What the node does with a sample (``SetpointBuffer.offer_sample``)."""

    PROCESS = "process"            # run the law on Decision.pairing now
    WAIT = "wait"                  # its setpoint has not arrived: wait (arm the timer)
    ANSWER_AGAIN = "answer_again"  # the step answered last, re-sent: publish the same command
    IGNORE = "ignore"              # an older step, or the waiting sample re-sent


@dataclass(frozen=True)
class Pairing:
    """A sample to answer now: ``setpoint`` of its stamp, or None (stale: hold the last one).

    stale_began: the stream just went stale with this answer (log it once); stale_ended: a
    setpoint came back with this answer after a stale period.
    """

    sample: Any
    step: int
    key: int
    setpoint: Any | None
    stale_began: bool = False
    stale_ended: bool = False


@dataclass(frozen=True)
class Decision:
    """Result of ``offer_sample``: the action and, for PROCESS, the pairing."""

    action: Action
    pairing: Pairing | None = None


class SetpointBuffer:
    """Setpoints by stamp key and the one sample waiting for its setpoint (module docstring).

    capacity: most setpoints kept (>= 1); beyond it the one with the smallest key is dropped
    (``dropped`` counts them). Attributes: ``stale`` (the stream is considered stopped),
    ``has_setpoint`` (any setpoint ever arrived: before the first one a waiting sample is not
    timed out), ``last_step`` (step of the last answer, None before), ``waiting`` (a sample waits).
    """

    def __init__(self, capacity: int = 100_000):
        if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity < 1:
            raise ControlConfigError(
                f"setpoint buffer: capacity must be a positive integer, got {capacity!r}"
            )
        self.capacity = capacity
        self._setpoints: dict[int, Any] = {}
        self._keys: list[int] = []  # heap of the keys in _setpoints (lazy: stale entries skipped)
        self._pending: tuple | None = None  # (key, step, sample)
        self.stale = False
        self.has_setpoint = False
        self.last_step: int | None = None
        self.dropped = 0

    def __len__(self) -> int:
        return len(self._setpoints)

    def holds(self, key: int) -> bool:
        """A setpoint of stamp ``key`` is in the buffer (not yet used)."""
        return key in self._setpoints

    @property
    def waiting(self) -> bool:
        return self._pending is not None

    def next_held(self) -> Any | None:
        """The held setpoint of the smallest stamp (the next sample's, in a run that flows), or
        None when the buffer is empty; nothing changes but the heap's lazy clean-up."""
        keys = self._keys
        while keys:
            sp = self._setpoints.get(keys[0])
            if sp is not None:
                return sp
            heapq.heappop(keys)  # a key used or dropped already
        return None

    # ---- internals ---------------------------------------------------------------------------
    def _pop_oldest(self) -> None:
        while self._keys:
            k = heapq.heappop(self._keys)
            if k in self._setpoints:
                del self._setpoints[k]
                return

    def _drop_older_than(self, key: int) -> None:
        while self._keys and self._keys[0] < key:
            self._setpoints.pop(heapq.heappop(self._keys), None)

    def _answer(self, key: int, step: int, sample: Any, setpoint: Any | None) -> Pairing:
        began = ended = False
        if setpoint is None:
            began = not self.stale
            self.stale = True
        elif self.stale:
            self.stale = False
            ended = True
        self.last_step = step
        self._drop_older_than(key)
        return Pairing(sample, step, key, setpoint, began, ended)

    # ---- inputs ------------------------------------------------------------------------------
    def offer_setpoint(self, key: int, setpoint: Any) -> Pairing | None:
        """Store ``setpoint`` of stamp ``key``; returns the Pairing of the waiting sample it
        completes (answer it now), else None."""
        self.has_setpoint = True
        p = self._pending
        if p is not None and p[0] == key:
            self._pending = None
            self._setpoints.pop(key, None)
            return self._answer(key, p[1], p[2], setpoint)
        if key in self._setpoints:
            self._setpoints[key] = setpoint  # a repeat of the same stamp: the newest wins
            return None
        if len(self._setpoints) >= self.capacity:
            self._pop_oldest()
            self.dropped += 1
        heapq.heappush(self._keys, key)
        self._setpoints[key] = setpoint
        return None

    def offer_sample(self, key: int, step: int, sample: Any) -> Decision:
        """Decide what to do with sample ``step`` of stamp ``key`` (module docstring)."""
        if self.last_step is not None and step <= self.last_step:
            return Decision(Action.ANSWER_AGAIN if step == self.last_step else Action.IGNORE)
        if self._pending is not None:
            if self._pending[1] == step:
                return Decision(Action.IGNORE)  # re-sent while it waits for its setpoint
            self._pending = None  # a newer sample supersedes it (realtime)
        sp = self._setpoints.pop(key, None)
        if sp is None and not self.stale:
            self._pending = (key, step, sample)
            return Decision(Action.WAIT)
        return Decision(Action.PROCESS, self._answer(key, step, sample, sp))

    def expire(self) -> Pairing | None:
        """The wait timed out: the Pairing of the waiting sample with no setpoint (stale), or None
        when nothing waits."""
        p = self._pending
        if p is None:
            return None
        self._pending = None
        return self._answer(p[0], p[1], p[2], None)
