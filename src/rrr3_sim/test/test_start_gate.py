"""StartGate: the start conditions on a fake graph (the sample subscriber, the clock one,
required subscribers by name on every data topic and matched by DDS, required clock
subscribers), the decision after the wait and its bound; node-name rules."""

import pytest

from rrr3_sim.errors import SimError
from rrr3_sim.start_gate import StartGate, Subscriber, node_names, subscriber_matches

TOPICS = ("/clock", "/actuators/state", "/platform/state", "/simulator/status")


class FakeGraph:
    """Writers are topic names; ``subs[topic]`` the graph's subscriptions, ``matched[topic]``
    what DDS matched."""

    def __init__(self):
        self.subs: dict[str, list[Subscriber]] = {t: [] for t in TOPICS}
        self.matched_ = {t: 0 for t in TOPICS}

    def subscribe(self, node, topics=TOPICS, namespace="/", matched=True, matchable=True):
        for t in topics:
            self.subs[t].append(Subscriber(namespace, node, matchable))
            self.matched_[t] += int(matched and matchable)

    def topic(self, w):
        return w

    def matched(self, w):
        return self.matched_[w]

    def subscribers(self, w):
        return list(self.subs[w])


def _gate(required=(), required_clock=(), after_clock=False, start_wait=0.0, timing="lockstep"):
    return StartGate(timing, required, required_clock, after_clock, start_wait, 5.0)


def _blockers(gate, g):
    return gate.blockers(g, "/actuators/state", "/clock", TOPICS)


def test_the_controller_alone_starts_a_run_without_required_names():
    g, gate = FakeGraph(), _gate()
    assert _blockers(gate, g) == ["nothing subscribes to /actuators/state"]
    g.subscribe("controller", ("/actuators/state",))
    assert _blockers(gate, g) == []
    assert gate.decide(0.1, []).start


def test_start_after_clock_subscriber_waits_for_any_clock_subscriber():
    g, gate = FakeGraph(), _gate(after_clock=True)
    g.subscribe("controller", ("/actuators/state",))
    assert _blockers(gate, g) == ["nothing subscribes to /clock"]
    g.subscribe("recorder", ("/clock",))
    assert _blockers(gate, g) == []


def test_a_required_subscriber_must_be_on_every_data_topic_and_matched():
    g, gate = FakeGraph(), _gate(required=["recorder"])
    g.subscribe("controller", ("/actuators/state",))
    assert gate.missing(g, TOPICS, gate.required) == [f"recorder on {t}" for t in TOPICS]
    g.subscribe("recorder", TOPICS[:-1], namespace="/cell2")  # any namespace for a plain name
    assert gate.missing(g, TOPICS, gate.required) == ["recorder on /simulator/status"]
    g.subscribe("recorder", ("/simulator/status",), matched=False)  # in the graph, not matched
    assert gate.missing(g, TOPICS, gate.required) == ["/simulator/status: 0 of 1 subscribers "
                                                      "matched"]
    assert _blockers(gate, g) == ["required_subscribers /simulator/status: 0 of 1 subscribers "
                                  "matched"]
    g.matched_["/simulator/status"] = 1
    assert _blockers(gate, g) == []


def test_a_transient_local_subscriber_is_not_waited_for():
    g, gate = FakeGraph(), _gate(required=["recorder"])
    g.subscribe("controller", ("/actuators/state",))
    g.subscribe("recorder")
    g.subscribe("latched_viewer", ("/clock",), matchable=False)
    assert _blockers(gate, g) == []


def test_required_clock_subscribers_and_their_counts():
    g, gate = FakeGraph(), _gate(required_clock=["/trajectory"])
    g.subscribe("controller", ("/actuators/state",))
    g.subscribe("trajectory", ("/clock",), namespace="/cell2")  # '/trajectory' is exact
    assert _blockers(gate, g) == ["required_clock_subscribers /trajectory on /clock"]
    g.subscribe("trajectory", ("/clock",), matched=False)
    assert _blockers(gate, g) == ["required_clock_subscribers /clock: 1 of 2 subscribers "
                                  "matched"]
    # with required_subscribers as well, /clock's count is among theirs, not repeated
    both = _gate(required=["trajectory"], required_clock=["/trajectory"])
    why = _blockers(both, g)
    assert [b.split(" ")[0] for b in why] == ["required_subscribers"]
    assert "/clock: 1 of 2 subscribers matched" in why[0]


def test_the_decision_waits_logging_only_with_required_names_and_gives_up_after_the_bound():
    blockers = ["nothing subscribes to /actuators/state", "required_subscribers rec on /clock"]
    plain = _gate()
    assert plain.decide(1.0, blockers) == plain.decide(1.0, blockers[:1])
    assert plain.decide(1.0, blockers).waiting is None and not plain.decide(1.0, blockers).start
    named = _gate(required=["rec"])
    d = named.decide(1.04, blockers)
    assert not d.start and d.stop is None
    assert d.waiting == ("waiting 1.0 s to start: nothing subscribes to /actuators/state; "
                         "required_subscribers rec on /clock")
    d = named.decide(5.0, blockers)
    assert d.stop == ("lockstep: not started, so no command for step 0, within command_timeout "
                      "= 5 s (nothing subscribes to /actuators/state; required_subscribers rec "
                      "on /clock): is the controller running (and every required subscriber), "
                      "on this domain and namespace? Stopping.")
    bounded = _gate(start_wait=0.5, timing="realtime")
    assert bounded.decide(0.49, blockers).stop is None
    assert bounded.decide(0.5, blockers).stop.startswith(
        "realtime: not started, so no command for step 0, within start_wait_timeout = 0.5 s (")


def test_node_names_and_matches():
    assert node_names({"k": ["recorder", "/cell2/recorder", "/x"]}, "k") == (
        "recorder", "/cell2/recorder", "/x")
    for bad in ("", "cell2/recorder", "/cell2/"):
        with pytest.raises(SimError, match="k: .* are not node names"):
            node_names({"k": [bad]}, "k")
    assert subscriber_matches("recorder", "/cell2", "recorder")
    assert subscriber_matches("/cell2/recorder", "/cell2/", "recorder")
    assert not subscriber_matches("/recorder", "/cell2", "recorder")
    assert not subscriber_matches("recorder", "/", "recorder2")


# required_subscribers: a required node (a recorder) subscribing to the samples does not start
# the run; a subscriber besides it (the controller) must be on the sample topic, matched by DDS (a
# hand-started graph otherwise started on the recorder's subscription and re-sent sample 0 until
# the controller came).


def test_the_recorder_alone_does_not_start_the_run_the_controller_does():
    gate = StartGate("lockstep", ["recorder"], (), False, 0.0, 5.0)
    g = FakeGraph()
    g.subscribe("recorder")
    assert _blockers(gate, g) == ["nothing but required_subscribers recorder subscribes to "
                                  "/actuators/state (no controller)"]
    g.subscribe("controller", ("/actuators/state",), matched=False)  # in the graph only
    assert _blockers(gate, g) == ["required_subscribers /actuators/state: 1 of 2 subscribers "
                                  "matched"]
    g.matched_["/actuators/state"] += 1
    assert _blockers(gate, g) == []
    assert [s.node_name for s in gate.answerers(g, "/actuators/state")] == ["controller"]


def test_without_required_subscribers_any_sample_subscriber_starts_it():
    gate = StartGate("lockstep", (), (), False, 0.0, 5.0)
    g = FakeGraph()
    g.subscribe("recorder")
    assert _blockers(gate, g) == []
