"""PeerDeparture: true once peers were seen and then none is left, never before any was seen;
the count is asked at most once a period."""

from rrr3_common.peer_departure import PeerDeparture


def test_seen_then_gone_and_it_stays_gone():
    w = PeerDeparture(period=1.0)
    assert [w.observe(n) for n in (0, 0, 2, 1)] == [False, False, False, False]
    assert w.seen and not w.gone
    assert w.observe(0) and w.observe(3)  # gone is final: a later writer is another run's


def test_the_count_is_asked_at_most_once_a_period():
    w = PeerDeparture(period=0.5)
    calls = []

    def count():
        calls.append(1)
        return 1 if len(calls) == 1 else 0

    assert not w.check(10.0, count) and len(calls) == 1   # the first look at once
    assert not w.check(10.4, count) and len(calls) == 1   # within the period: no look
    assert w.check(10.5, count) and len(calls) == 2
    assert w.check(11.5, count) and len(calls) == 2       # gone: no more looks


def test_on_gone_is_called_once_at_the_look_that_finds_the_peers_gone():
    calls = []
    w = PeerDeparture(period=1.0, on_gone=lambda: calls.append(len(calls)))
    w.observe(1)
    assert not calls
    assert w.observe(0) and calls == [0]
    assert w.observe(0) and w.observe(2) and calls == [0]
