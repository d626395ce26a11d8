"""rrr3_common.step_batch.StepBatch: the span, due, take (numbered, emptied), pooled slots
handed out again after a take, kept messages not copied, an empty span skipped without a number,
the live rule."""
from __future__ import annotations

import pytest

from rrr3_common.step_batch import StepBatch


class _Msg:
    made = 0

    def __init__(self) -> None:
        _Msg.made += 1
        self.step = -1


def test_a_batch_is_due_once_it_spans_its_steps_and_take_numbers_it():
    b = StepBatch(3)
    for k in range(2):
        b.slot("state", _Msg).step = k
        b.note_step(k)
        assert not b.due()
    b.slot("state", _Msg).step = 2
    b.note_step(2)
    kept = object()
    b.add("commands", kept)
    assert b.due() and len(b) == 4
    seq, first, last, items = b.take()
    assert (seq, first, last) == (0, 0, 2)
    assert [m.step for m in items["state"]] == [0, 1, 2] and items["commands"] == [kept]
    assert len(b) == 0 and not b.due() and b.sequence == 1


def test_pooled_messages_are_reused_after_a_take():
    _Msg.made = 0
    b = StepBatch(2)
    first = [b.slot("state", _Msg) for _ in range(2)]
    b.note_step(0)
    b.note_step(1)
    b.take()
    again = [b.slot("state", _Msg) for _ in range(3)]
    assert again[:2] == first and _Msg.made == 3  # only the third is new


def test_an_empty_span_is_skipped_without_a_number():
    b = StepBatch(1)
    b.note_step(5)
    assert b.due() and len(b) == 0
    b.skip()
    assert not b.due() and b.sequence == 0


def test_the_live_rule_and_bad_sizes():
    b = StepBatch(10, live_decimation=10)
    assert b.live_every(1) == 10 and b.live_every(20) == 200
    assert [k for k in range(35) if b.live(k, b.live_every(1))] == [0, 10, 20, 30]
    with pytest.raises(ValueError):
        StepBatch(0)
    with pytest.raises(ValueError):
        StepBatch(5, live_decimation=0)


def test_columns_gather_numbers_count_their_rows_and_are_handed_over_by_take():
    b = StepBatch(2)
    for k in range(2):
        b.put("state_step", "Q", (k,), row=True)
        b.put("state_position", "d", (0.1 * k, 0.2, 0.3))
        b.note_step(k)
    b.add("commands", "kept")
    assert len(b) == 3 and b.due()
    _seq, _first, _last, items = b.take()
    assert list(items["state_step"]) == [0, 1]
    assert getattr(items["state_step"], "typecode", None) == "Q"
    assert list(items["state_position"]) == [0.0, 0.2, 0.3, 0.1, 0.2, 0.3]
    assert items["commands"] == ["kept"] and len(b) == 0
    b.put("state_step", "Q", (2,), row=True)  # a new column: the taken one stays as it was
    assert list(items["state_step"]) == [0, 1] and len(b) == 1
    assert list(b.take()[3]["state_step"]) == [2]
