"""rrr3_recording.unbatched_watch without ROS: a batch topic without a publisher while its
per-step topics have one is warned once, after the grace; one that gets a publisher, or is not
recorded, is no longer watched; per-step topics without publishers keep it waiting."""
from __future__ import annotations

from rrr3_recording.unbatched_watch import UnbatchedWatch

CARRIED = {"/simulator/batch": ["/clock", "/actuators/state"],
           "/controller/batch": ["/controller/status"]}


class _Graph:
    def __init__(self) -> None:
        self.publishers: dict[str, int] = {}
        self.now = 0.0

    def count(self, topic: str) -> int:
        return self.publishers.get(topic, 0)


def test_warned_once_after_the_grace():
    g = _Graph()
    watch = UnbatchedWatch(CARRIED, grace_s=3.0, clock=lambda: g.now)
    recorded = set(CARRIED)
    assert watch.check(recorded, g.count) == [] and watch.watching   # nothing published yet
    g.publishers["/actuators/state"] = 1
    assert watch.check(recorded, g.count) == []                      # the grace starts
    g.now = 2.9
    assert watch.check(recorded, g.count) == []
    g.now = 3.0
    (warning,) = watch.check(recorded, g.count)
    assert "/actuators/state have publishers but /simulator/batch has none" in warning
    assert "record_batch_steps" in warning
    g.now = 10.0
    assert watch.check(recorded, g.count) == []                       # once
    assert watch.watching                                             # the controller's still


def test_a_batch_publisher_or_an_unrecorded_batch_topic_ends_the_watch():
    g = _Graph()
    watch = UnbatchedWatch(CARRIED, grace_s=0.0, clock=lambda: g.now)
    g.publishers.update({"/simulator/batch": 1, "/clock": 1, "/controller/status": 1})
    assert watch.check({"/simulator/batch"}, g.count) == []
    assert not watch.watching


def test_nothing_to_watch_without_batches():
    watch = UnbatchedWatch({}, grace_s=3.0)
    assert not watch.watching and watch.check(set(), lambda _t: 1) == []
