"""IntruderVerdict: the pairing at the first command of the session, intruders found by the graph
checks, writers without a node name (judged after UNNAMED_CHECKS checks, followed by their
endpoint gid), on the writers' lists the node hands over (no graph, no ROS)."""

from rrr3_sim.intruder_verdict import UNKNOWN_NODE, UNNAMED_CHECKS, IntruderVerdict, Writer

PLACEHOLDER = "_NODE_NAMESPACE_UNKNOWN_/" + UNKNOWN_NODE


def writer(gid, name=None, namespace="/"):
    if name is None:
        return Writer("_NODE_NAMESPACE_UNKNOWN_", UNKNOWN_NODE, (gid,) * 16)
    return Writer(namespace, name, (gid,) * 16)


CTL = writer(1, "controller")


def paired(*others):
    v = IntruderVerdict()
    assert v.note_session_command() and not v.note_session_command()  # True only the first time
    assert v.needs_pairing
    assert v.pair([CTL, *others]) == ("/controller" if not others else "")
    assert not v.needs_pairing
    return v


def test_writer_names_are_fully_qualified():
    assert writer(1, "c").name == "/c" and writer(1, "c", "/cell2").name == "/cell2/c"
    assert writer(1, "c", "/cell2/").name == "/cell2/c"
    assert writer(1).name == PLACEHOLDER and not writer(1).named and writer(2, "c").named


def test_no_verdict_before_the_first_command_of_the_session():
    v = IntruderVerdict()
    assert not v.needs_pairing
    check = v.check([CTL, writer(2, "stray")])
    assert check.new == () and v.intruders == [] and v.paired is None
    assert v.command_publishers == ["/controller", "/stray"]


def test_the_one_writer_at_the_first_command_is_paired_and_a_later_one_is_an_intruder():
    v = paired()
    assert v.check([CTL]).new == () and v.command_publishers == ["/controller"]
    check = v.check([CTL, writer(2, "stray")])
    assert check.new == ("/stray",) and check.writers == 2
    assert check.names == ("/controller", "/stray")
    assert v.check([CTL, writer(2, "stray")]).new == ()  # reported once
    assert v.intruders == ["/stray"]
    v.check([CTL])  # gone from the graph: still listed
    assert v.intruders == ["/stray"] and v.command_publishers == ["/controller"]


def test_a_second_writer_under_the_paired_name_is_an_intruder():
    v = paired()
    assert v.check([CTL, writer(9, "controller")]).new == ("/controller",)


def test_several_writers_at_the_first_command_are_all_suspects():
    v = paired(writer(2, "early_stray"))
    assert v.paired == ""
    assert v.check([CTL, writer(2, "early_stray")]).new == ("/controller", "/early_stray")
    v2 = paired(writer(2, "early_stray"))
    assert v2.check([CTL]).new == ()  # one writer left: nothing to report


def test_the_pairing_waits_for_named_writers():
    v = IntruderVerdict()
    v.note_session_command()
    assert v.pair([]) is None and v.needs_pairing  # nothing on the graph yet
    for _ in range(UNNAMED_CHECKS):
        assert v.pair([writer(1)]) is None  # nameless: wait
    assert v.pair([writer(1)]) is None  # still nameless and nothing named: no pairing
    assert v.pair([CTL]) == "/controller"


def test_a_nameless_writer_beside_a_named_one_defers_the_pairing_then_all_are_suspects():
    v = IntruderVerdict()
    v.note_session_command()
    for _ in range(UNNAMED_CHECKS):
        assert v.pair([CTL, writer(2)]) is None
    assert v.pair([CTL, writer(2)]) == ""  # nameless too long: two writers, none is paired


def test_the_four_orders_of_a_nameless_intruder():
    """Named a new intruder; named as one already listed; named as the paired controller (a
    restarted controller's new writer); gone without a name while another intruder comes."""
    v = paired()

    def shows(*others, checks=1):
        for _ in range(checks):
            last = v.check([CTL, *others])
        return last

    # nameless: no verdict for UNNAMED_CHECKS - 1 checks, then judged as it is
    assert shows(writer(2), checks=UNNAMED_CHECKS - 1).new == ()
    assert v.command_publishers == ["/controller"]
    assert shows(writer(2)).new == (PLACEHOLDER,) and v.intruders == [PLACEHOLDER]
    # 1. named: the placeholder goes, the name is a new intruder
    assert shows(writer(2, "stray")).new == ("/stray",) and v.intruders == ["/stray"]
    # 2. a second writer of /stray, nameless too long, then named /stray: listed once
    shows(writer(2, "stray"), writer(3), checks=UNNAMED_CHECKS)
    assert v.intruders == ["/stray", PLACEHOLDER]
    assert shows(writer(2, "stray"), writer(3, "stray")).new == ()
    assert v.intruders == ["/stray"]
    # 3. the paired controller's new writer, nameless too long, then named: two under its name
    shows(writer(2, "stray"), writer(4), checks=UNNAMED_CHECKS)
    assert v.intruders == ["/stray", PLACEHOLDER]
    shows(writer(2, "stray"), writer(4, "controller"))
    assert v.intruders == ["/stray", "/controller"]
    # 4. reported nameless, gone without a name, another intruder named: both listed
    shows(writer(5), checks=UNNAMED_CHECKS)
    assert v.intruders == ["/stray", "/controller", PLACEHOLDER]
    assert shows(writer(6, "other")).new == ("/other",)
    assert v.intruders == ["/stray", "/controller", PLACEHOLDER, "/other"]
