"""rrr3_recording.recorded_topic and topic_table without ROS: a QoS switch keeps the old
subscription until the new one matched every publisher (or the switch timed out), writes what
both deliver once, and the table's subscriptions follow the switch."""
from __future__ import annotations

from types import SimpleNamespace

from rrr3_recording.recorded_topic import SWITCH_TIMEOUT_S, RecordedTopic
from rrr3_recording.topic_table import TopicTable


def _qos(durability: str, reliability: str = "reliable"):
    return SimpleNamespace(durability=durability, reliability=reliability)


def test_a_qos_switch_from_begin_to_end():
    table = TopicTable()
    rec = table.add(RecordedTopic("/setpoint", "rrr3_msgs/msg/CartesianSetpoint"))
    rec.sub, rec.qos = "old", _qos("transient_local")
    table.subscribed(rec, "old", rec.qos)
    want = _qos("volatile")
    assert rec.calls_for_switch(want, rec.qos)
    assert not rec.calls_for_switch(_qos("transient_local"), rec.qos)
    table.subscribed(rec, "new", want)
    rec.begin_switch(want, "new", now=100.0)
    assert (rec.sub, rec.old_sub, rec.qos) == ("new", "old", want)
    assert table.subscriptions() == ["old", "new"] and table.subscription_of("/setpoint") == "new"
    assert table.qos["/setpoint"] is want
    # both deliver: each payload once, whichever comes first
    assert rec.first_delivery("old", b"a") and not rec.first_delivery("new", b"a")
    assert rec.first_delivery("new", b"b") and not rec.first_delivery("old", b"b")
    assert not rec.switch_over(matched=1, publishers=2, now=101.0)
    assert rec.switch_over(matched=2, publishers=2, now=101.0)
    assert rec.switch_over(matched=0, publishers=2, now=100.0 + SWITCH_TIMEOUT_S + 0.1)
    old = rec.take_old()
    table.unsubscribed(old)
    rec.end_switch()
    assert old == "old" and rec.old_sub is None and table.subscriptions() == ["new"]
    assert rec.first_delivery("new", b"a") and rec.first_delivery("new", b"a")   # no pairing


def test_the_table_lists_types_pending_and_takes_its_subscriptions():
    table = TopicTable()
    rec = table.add(RecordedTopic("/clock", "rosgraph_msgs/msg/Clock"))
    table.add(RecordedTopic("/odd", "not/msg/Installed"))    # remembered, never subscribed
    table.pending.append("/later")
    rec.sub = "s"
    table.subscribed(rec, "s", _qos("volatile"))
    assert table.types() == {"/clock": "rosgraph_msgs/msg/Clock"}
    assert "/odd" in table and "/later" not in table and len(table) == 2
    assert table["/clock"] is rec and list(table) == ["/clock", "/odd"]
    assert table.waiting() == ["/clock", "/odd", "/later"] and table.get("/x") is None
    assert table.take_subscriptions() == ["s"] and table.subscriptions() == []
