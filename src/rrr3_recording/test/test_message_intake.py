"""rrr3_recording.message_intake without ROS: a plain payload written as received (its topic
connected at the first message), a routed batch written as its per-step messages, a payload the
other subscription of a QoS switch delivered already left out, coverage gaps and garbled batches
returned as notes, and the stop on a write error (reason kept, on_stop once, the bag finalised with
the batch counters, nothing written after it); close is idempotent.
"""
from __future__ import annotations

import json

import pytest
import yaml
from test_batch_routing import CTL_BATCH, STATUS, STORE, _ctl_batch, _status

from rrr3_recording.bag_io import read_messages
from rrr3_recording.batch_routing import BATCH, GARBLED_BATCH, BatchRouting
from rrr3_recording.batches import BATCH_KEY
from rrr3_recording.errors import BagWriteError
from rrr3_recording.message_intake import GAP, MessageIntake
from rrr3_recording.recorded_topic import RecordedTopic
from rrr3_recording.recording import BagRecording


def _intake(tmp_path, routing=None):
    bag = BagRecording(tmp_path / "bag", "mcap", flush_period=0.0)
    calls: dict[str, list] = {"connect": [], "stop": [], "error": []}

    def connect(topic: str, msgtype: str) -> None:
        calls["connect"].append(topic)
        bag.connect(topic, msgtype)

    intake = MessageIntake(bag, routing, connect,
                           on_stop=lambda reason, n: calls["stop"].append((reason, n)),
                           error=calls["error"].append)
    return bag, intake, calls


def _cdr(step: int) -> bytes:
    return bytes(STORE.serialize_cdr(_status(step), STATUS))


def test_plain_payloads_are_written_as_received_and_gaps_noted(tmp_path):
    bag, intake, calls = _intake(tmp_path)
    rec = RecordedTopic("/controller/status", STATUS)
    bag.add_topic(rec.name, STATUS)
    assert intake.receive(rec, "sub", _cdr(0), 10) == []
    assert intake.receive(rec, "sub", _cdr(1), 15) == []    # a sample every step
    notes = intake.receive(rec, "sub", _cdr(4), 20)
    assert [n.kind for n in notes] == [GAP] and "/controller/status" in notes[0].text
    assert calls["connect"] == ["/controller/status"]      # once, at the first message
    assert intake.close() is True and intake.close() is False
    got = read_messages(tmp_path / "bag")["/controller/status"]
    assert [(t, int(m.step)) for t, m in got] == [(10, 0), (15, 1), (20, 4)]


def test_a_switch_writes_what_both_subscriptions_deliver_once(tmp_path):
    bag, intake, _calls = _intake(tmp_path)
    rec = RecordedTopic("/controller/status", STATUS)
    rec.sub = "old"
    rec.begin_switch("qos", "new", now=0.0)
    for k, sub in [(0, "old"), (0, "new"), (1, "new"), (1, "old"), (2, "old")]:
        intake.receive(rec, sub, _cdr(k), 10 + k)
    intake.close()
    assert bag.counts == {"/controller/status": 3}


def test_a_batch_is_written_as_its_messages_and_a_garbled_one_noted(tmp_path):
    routing = BatchRouting(STORE)
    bag, intake, _calls = _intake(tmp_path, routing)
    routing.subscribed_instead({"/controller/status": STATUS}, bag)
    rec = RecordedTopic("/controller/batch", CTL_BATCH, BATCH)
    assert intake.receive(rec, "sub", _ctl_batch(0, range(5)), 10**9) == []
    notes = intake.receive(rec, "sub", b"garbage", 2 * 10**9)
    assert [n.kind for n in notes] == [GARBLED_BATCH]
    intake.close()
    assert bag.counts == {"/controller/status": 5}
    info = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]
    counts = json.loads(info["custom_data"][BATCH_KEY])
    assert counts["/controller/batch"] == {"received": 1, "garbled": 1, "lost": 0, "messages": 5}


def test_a_write_error_stops_the_recording(tmp_path, monkeypatch):
    bag, intake, calls = _intake(tmp_path)
    rec = RecordedTopic("/controller/status", STATUS)
    intake.receive(rec, "sub", _cdr(0), 1)

    def full_disk(*_args, **_kw):
        raise BagWriteError("cannot write: disk full")

    monkeypatch.setattr(bag, "write", full_disk)
    intake.receive(rec, "sub", _cdr(1), 2)
    assert bag.closed and bag.error == "cannot write: disk full"
    assert calls["stop"] == [("cannot write: disk full", 1)]
    assert intake.receive(rec, "sub", _cdr(2), 3) == [] and len(calls["stop"]) == 1
    assert intake.close() is False and calls["error"] == []
    assert [int(m.step) for _t, m in read_messages(tmp_path / "bag")["/controller/status"]] == [0]


def test_a_bag_that_cannot_be_finalised_is_logged(tmp_path, monkeypatch):
    bag, intake, calls = _intake(tmp_path)
    monkeypatch.setattr(bag.writer, "close", lambda: (_ for _ in ()).throw(OSError("gone")))
    monkeypatch.setattr(bag.writer, "abort", lambda: None)
    intake.close()
    assert len(calls["error"]) == 1 and "cannot finalise" in calls["error"][0]
    assert "reindex" in calls["error"][0]


@pytest.mark.parametrize("due", [False, True])
def test_flush_if_due_flushes_only_when_due(tmp_path, monkeypatch, due):
    bag, intake, _calls = _intake(tmp_path)
    flushed = []
    monkeypatch.setattr(bag, "flush_due", lambda: due)
    monkeypatch.setattr(bag, "flush", lambda: flushed.append(1))
    intake.flush_if_due()
    assert flushed == ([1] if due else [])
    intake.close()
