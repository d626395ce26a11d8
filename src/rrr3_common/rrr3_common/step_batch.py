"""Per-step messages gathered into batches for a recorder in another process (no ROS import).

A node that makes one message per step on several topics (the simulator, the controller's
status) hands a separate recorder all of them in one batch message every ``steps`` steps
(rrr3_msgs SimulatorBatch, ControllerStatusBatch; docs/recording.md, "Batches"), so that its
per-step topics need not reach the recorder's process one delivery each. ``StepBatch`` holds one
batch being filled:

    batch = StepBatch(10, live_decimation=10)
    m = batch.slot("status", SimulatorStatus)  # a message to fill (pooled: reused after take())
    batch.add("commands", received)          # a message kept as it is (no copy)
    batch.put("clock_ns", "q", (ns,), row=True)  # numbers appended to a column (array.array)
    batch.note_step(k)                       # the span: first .. last step
    if batch.due(): seq, first, last, items = batch.take()
    batch.live(k, every)                     # the live topic's decimated rule: k % every == 0

Pooled messages are handed out again once the batch is taken: the node serialises the batch
(publish) before it fills the next one, so no message is allocated in a steady run. Columns are
flat ``array.array`` of numbers (the batch message's primitive sequences: one or three values a
message, no nested message to convert when it is serialised); ``put(..., row=True)`` on a
message's first column counts the message.
"""

from __future__ import annotations

from array import array
from collections.abc import Callable, Iterable
from typing import Any

__all__ = ["StepBatch"]


class StepBatch:
    """One batch of per-step messages being filled (module docstring). steps: a batch is due
    once it spans this many steps (>= 1); live_decimation: with batching the live topics carry
    every N-th of their messages (``live_every``)."""

    def __init__(self, steps: int, live_decimation: int = 1) -> None:
        if steps < 1 or live_decimation < 1:
            raise ValueError(f"batch steps ({steps}) and live_decimation ({live_decimation}) "
                             "must be >= 1")
        self.steps = int(steps)
        self.live_decimation = int(live_decimation)
        #: the sequence number of the batch being filled (0, 1, 2 ...)
        self.sequence = 0
        self.first: int | None = None
        self.last: int | None = None
        self._items: dict[str, list[Any]] = {}
        self._pools: dict[str, list[Any]] = {}
        self._columns: dict[str, array] = {}
        self._rows = 0

    def slot(self, field: str, factory: Callable[[], Any]) -> Any:
        """A message of ``field`` to fill, kept in the batch: a pooled one of an earlier batch,
        or ``factory()``. A field is either pooled (``slot``) or not (``add``), never both."""
        items = self._items.setdefault(field, [])
        pool = self._pools.setdefault(field, [])
        if len(items) < len(pool):
            msg = pool[len(items)]
        else:
            msg = factory()
            pool.append(msg)
        items.append(msg)
        return msg

    def add(self, field: str, msg: Any) -> None:
        """Keep ``msg`` (not copied: the caller never changes it afterwards) in ``field``."""
        self._items.setdefault(field, []).append(msg)

    def put(self, field: str, typecode: str, values: Iterable[float], row: bool = False) -> None:
        """Append ``values`` to the column ``field`` (an ``array.array`` of ``typecode``: 'q'
        int64, 'Q' uint64, 'd' float64); ``row``: they begin a message (counted in len)."""
        col = self._columns.get(field)
        if col is None:
            col = self._columns[field] = array(typecode)
        col.extend(values)
        self._rows += row

    def note_step(self, step: int) -> None:
        """A message of step ``step`` went in: the span grows to it."""
        if self.first is None:
            self.first = step
        self.last = step if self.last is None else max(self.last, step)

    def __len__(self) -> int:
        """Messages in the batch, every field (a column group's: its ``row`` puts)."""
        return sum(len(v) for v in self._items.values()) + self._rows

    def due(self) -> bool:
        """True once the batch spans ``steps`` steps."""
        return (self.first is not None and self.last is not None
                and self.last - self.first + 1 >= self.steps)

    def take(self) -> tuple[int, int, int, dict[str, Any]]:
        """(sequence, first step, last step, field -> messages) of the batch, which is then
        emptied (its pooled messages handed out again) and numbered on. The lists are the
        caller's to publish before the next ``slot``; the columns (field -> array.array) are in
        the same mapping, handed over (the next batch fills new ones)."""
        out = (self.sequence, self.first or 0, self.last if self.last is not None else 0,
               {**{k: list(v) for k, v in self._items.items()}, **self._columns})
        for v in self._items.values():
            v.clear()
        self._columns = {k: array(v.typecode) for k, v in self._columns.items()}
        self._rows = 0
        self.sequence += 1
        self.first = self.last = None
        return out

    def skip(self) -> None:
        """End an empty span (nothing to publish): the next message begins a new one, the
        sequence number stays (a recorder counts a gap in it as a lost batch)."""
        self.first = self.last = None

    def live_every(self, decimation: int) -> int:
        """Live period [steps] of a topic made every ``decimation`` steps."""
        return max(1, int(decimation)) * self.live_decimation

    @staticmethod
    def live(step: int, every: int) -> bool:
        """The live topic carries the message of ``step`` (every ``every`` steps)."""
        return step % every == 0
