"""Whether the peers a node serves have come and gone: the end of a run seen from a node of the
graph (core: no rclpy).

A node executable of the cell that runs "until stopped" (the trajectory, the controller, the
recorder) ends with the run when its ``exit_on_done`` parameter is true: once the writers it
depends on (the simulator's /clock or samples; for the recorder every writer of its topics) had
been there and none is left. The simulator leaves the graph when its run is over (done, stopped
with an error, interrupted; a killed one when its DDS participant's lease expires), after its
readers acknowledged its last samples (``rrr3_common.qos.wait_for_acks_on_exit``).
``PeerDeparture`` holds the "seen, then gone" state; the node gives it a count of peers (matched
writers of a subscription, or the graph's publishers), at most every ``period`` [s wall], so the
look costs nothing per step.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["PeerDeparture"]


class PeerDeparture:
    """Seen, then gone: ``check(now, count)`` is true from the first look that finds no peer
    after one that found some (and stays true). ``count()`` is called at most every ``period``
    [s wall] (the first call at once); ``seen``: a peer was found at some look. ``on_gone``, if
    given, is called once, at the look that finds the peers gone (a node logs why it ends)."""

    #: The default time between two looks [s wall].
    PERIOD_S = 0.5

    def __init__(self, period: float = PERIOD_S,
                 on_gone: Callable[[], None] | None = None) -> None:
        self.period = float(period)
        self.on_gone = on_gone
        self.seen = False
        self.gone = False
        self._next = float("-inf")

    def check(self, now: float, count: Callable[[], int]) -> bool:
        """Look (``count()``) when ``period`` has passed since the last look; whether the peers
        have come and gone."""
        if not self.gone and now >= self._next:
            self._next = now + self.period
            self.observe(count())
        return self.gone

    def observe(self, n: int) -> bool:
        """One look that found ``n`` peers; whether they have come and gone."""
        if n > 0:
            self.seen = True
        elif self.seen and not self.gone:
            self.gone = True
            if self.on_gone is not None:
                self.on_gone()
        return self.gone
