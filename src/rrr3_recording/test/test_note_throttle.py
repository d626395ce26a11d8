"""rrr3_recording.note_throttle without ROS: each note kind passes at most once per period (the
first at once), kinds independently, as rclpy's throttle_duration_sec per call site."""
from __future__ import annotations

from rrr3_recording.batch_routing import Note
from rrr3_recording.note_throttle import NoteThrottle


def test_each_kind_at_most_once_per_period():
    now = [0.0]
    throttle = NoteThrottle(1.0, clock=lambda: now[0])
    gap, lost = Note("gap", "g1"), Note("lost batches", "l1")
    assert throttle.passed([gap, Note("gap", "g2"), lost]) == [gap, lost]
    now[0] = 0.99
    assert throttle.passed([Note("gap", "g3")]) == []
    now[0] = 1.0
    assert throttle.passed([Note("gap", "g4"), Note("lost batches", "l2")]) == [
        Note("gap", "g4"), Note("lost batches", "l2")]
    now[0] = 1.5
    assert throttle.passed([Note("garbled window", "w")]) == [Note("garbled window", "w")]
    assert throttle.passed([]) == []
