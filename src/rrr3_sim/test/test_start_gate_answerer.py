"""StartGate with required_subscribers: a required node (a recorder) subscribing to the samples
does not start the run; a subscriber besides it (the controller) must be on the sample topic,
matched by DDS (a hand-started graph otherwise started on the recorder's subscription and re-sent
sample 0 until the controller came)."""

from rrr3_sim.start_gate import StartGate, Subscriber

TOPICS = ("/clock", "/actuators/state", "/platform/state", "/simulator/status")


class FakeGraph:
    """Writers are topic names; ``subs[topic]`` the graph's subscriptions, ``matched[topic]``
    what DDS matched."""

    def __init__(self):
        self.subs: dict[str, list[Subscriber]] = {t: [] for t in TOPICS}
        self.matched_ = {t: 0 for t in TOPICS}

    def subscribe(self, node, topics=TOPICS, matched=True):
        for t in topics:
            self.subs[t].append(Subscriber("/", node, True))
            self.matched_[t] += int(matched)

    def topic(self, w):
        return w

    def matched(self, w):
        return self.matched_[w]

    def subscribers(self, w):
        return list(self.subs[w])


def _blockers(gate, g):
    return gate.blockers(g, "/actuators/state", "/clock", TOPICS)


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
