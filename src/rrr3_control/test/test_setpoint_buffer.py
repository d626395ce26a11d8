"""SetpointBuffer: pairing by stamp independent of arrival order, waiting, stale hold and recovery,
re-sent and superseded samples, bounded memory."""
from __future__ import annotations

import itertools
import random

import pytest

from rrr3_control.errors import ControlConfigError
from rrr3_control.setpoint_buffer import Action, SetpointBuffer


def _drive(events, buf=None):
    """Feed ('sp', k) / ('sample', k) events (setpoint value 'sp<k>', sample value 's<k>', key k,
    step k); returns the answered (step, setpoint) pairs in answer order."""
    buf = SetpointBuffer() if buf is None else buf
    out = []
    for kind, k in events:
        if kind == "sp":
            p = buf.offer_setpoint(k, f"sp{k}")
            if p is not None:
                out.append((p.step, p.setpoint))
        else:
            d = buf.offer_sample(k, k, f"s{k}")
            if d.action is Action.PROCESS:
                out.append((d.pairing.step, d.pairing.setpoint))
    return out, buf


@pytest.mark.parametrize("seed", range(5))
def test_every_sample_gets_the_setpoint_of_its_stamp_whatever_the_arrival_order(seed):
    """Lockstep: sample k+1 only exists after sample k was answered; the setpoints may come at any
    time (before their sample, after it, all at once in random order)."""
    rng = random.Random(seed)
    n = 40
    setpoints = list(range(n))
    rng.shuffle(setpoints)
    buf = SetpointBuffer()
    answered = []
    sp_iter = iter(setpoints)
    for k in range(n):
        # some setpoints arrive before the sample, then the sample, then more until it is answered
        for sk in itertools.islice(sp_iter, rng.randint(0, 3)):
            p = buf.offer_setpoint(sk, f"sp{sk}")
            if p is not None:
                answered.append((p.step, p.setpoint))
        d = buf.offer_sample(k, k, f"s{k}")
        if d.action is Action.PROCESS:
            assert d.pairing is not None
            answered.append((d.pairing.step, d.pairing.setpoint))
        else:
            assert d.action is Action.WAIT and buf.waiting
        while len(answered) < k + 1:
            sk = next(sp_iter)
            p = buf.offer_setpoint(sk, f"sp{sk}")
            if p is not None:
                answered.append((p.step, p.setpoint))
    assert answered == [(k, f"sp{k}") for k in range(n)]
    assert not buf.stale and not buf.waiting


def test_setpoint_first_and_sample_first_give_the_same_pairs():
    a, _ = _drive([e for k in range(5) for e in (("sp", k), ("sample", k))])
    b, _ = _drive([e for k in range(5) for e in (("sample", k), ("sp", k))])
    c, _ = _drive([("sp", k) for k in range(5)] + [("sample", k) for k in range(5)])
    assert a == b == c == [(k, f"sp{k}") for k in range(5)]


def test_a_timed_out_wait_goes_stale_holds_and_recovers_when_setpoints_return():
    buf = SetpointBuffer()
    out, buf = _drive([("sp", 0), ("sample", 0)], buf)
    assert out == [(0, "sp0")]
    assert buf.offer_sample(1, 1, "s1").action is Action.WAIT
    p = buf.expire()  # the node's timer fired
    assert ((p.step, p.setpoint, p.stale_began, p.stale_ended) == (1, None, True, False)
            and buf.stale)
    assert buf.expire() is None  # nothing waits any more
    d = buf.offer_sample(2, 2, "s2")  # stale: answered at once, no second 'began'
    assert d.action is Action.PROCESS and d.pairing.setpoint is None and not d.pairing.stale_began
    buf.offer_setpoint(3, "sp3")  # the stream is back
    d = buf.offer_sample(3, 3, "s3")
    assert d.pairing.setpoint == "sp3" and d.pairing.stale_ended and not buf.stale
    assert buf.offer_sample(4, 4, "s4").action is Action.WAIT  # waits again, not stale


def test_re_sent_older_and_superseded_samples():
    buf = SetpointBuffer()
    _drive([("sp", 0), ("sample", 0)], buf)
    assert buf.offer_sample(0, 0, "s0").action is Action.ANSWER_AGAIN
    assert buf.last_step == 0
    assert buf.offer_sample(1, 1, "s1").action is Action.WAIT
    assert buf.offer_sample(1, 1, "s1 again").action is Action.IGNORE  # re-sent while it waits
    buf.offer_setpoint(2, "sp2")
    d = buf.offer_sample(2, 2, "s2")  # a newer sample supersedes the waiting one (realtime)
    assert d.action is Action.PROCESS and d.pairing is not None
    assert (d.pairing.step, d.pairing.sample) == (2, "s2")
    assert not buf.waiting
    assert buf.offer_setpoint(1, "sp1") is None  # the superseded sample is not answered late
    assert buf.offer_sample(1, 1, "s1").action is Action.IGNORE


def test_memory_is_bounded_and_old_setpoints_are_dropped():
    buf = SetpointBuffer(capacity=10)
    for k in range(100, 125):
        buf.offer_setpoint(k, f"sp{k}")
    assert len(buf) == 10 and buf.dropped == 15
    assert buf.offer_sample(105, 0, "s").action is Action.WAIT  # dropped (smallest keys first)
    d = buf.offer_sample(115, 1, "s")
    assert d.pairing is not None and d.pairing.setpoint == "sp115"
    assert len(buf) == 9  # 116..124: everything older than the answered stamp is gone
    for k in range(200, 1200):  # a long run: the heap does not grow without bound either
        buf.offer_setpoint(k, k)
        buf.offer_sample(k, k, k)
    assert len(buf) == 0 and len(buf._keys) <= 11


def test_a_repeated_setpoint_stamp_keeps_the_newest():
    buf = SetpointBuffer()
    buf.offer_setpoint(5, "old")
    buf.offer_setpoint(5, "new")
    assert len(buf) == 1
    pairing = buf.offer_sample(5, 0, "s").pairing
    assert pairing is not None and pairing.setpoint == "new"


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_capacity_must_be_a_positive_integer(bad):
    with pytest.raises(ControlConfigError, match="capacity"):
        SetpointBuffer(bad)


def test_next_held_is_the_setpoint_of_the_smallest_stamp_still_held():
    buf = SetpointBuffer()
    assert buf.next_held() is None
    for k in (3, 1, 2):
        buf.offer_setpoint(k, f"sp{k}")
    assert buf.next_held() == "sp1" and len(buf) == 3  # a look only
    pairing = buf.offer_sample(1, 1, "s1").pairing
    assert pairing is not None and pairing.setpoint == "sp1"
    assert buf.next_held() == "sp2"
    buf.offer_sample(3, 3, "s3")  # sample 2 skipped (real time): 2 dropped with it
    assert buf.next_held() is None and len(buf) == 0
