"""The standard command interfaces' translation (rrr3_sim.command_interfaces, no rclpy): a
Float64MultiArray answers the step awaiting a command, a JointState the step of its stamp, by
actuated joint name in any order; bad messages are bad commands with their reason; the arbiter
judges the result as it judges a TorqueCommand."""

from __future__ import annotations

import numpy as np
import pytest

from rrr3_common.params import load_node_settings
from rrr3_sim.command_arbiter import CommandArbiter, Verdict
from rrr3_sim.command_interfaces import COMMAND_INTERFACES, CommandTranslator
from rrr3_sim.counters import CommandCounters
from rrr3_sim.errors import SimError

ACT = ("active_joint_1", "active_joint_2", "active_joint_3")
OTHER = tuple(f"{k}_joint_{i}" for k in ("passive", "platform") for i in (1, 2, 3))
DT = 1e-3


def _tr(session=7):
    return CommandTranslator(session, DT, ACT, OTHER)


def test_the_parameter_offers_exactly_the_interfaces_of_the_core():
    schema = load_node_settings("rrr3_sim", "simulator_node")
    assert tuple(schema.specs["command_interface"].choices) == COMMAND_INTERFACES
    assert schema.defaults["command_interface"] == "torque_command"


def test_an_array_answers_the_step_awaiting_a_command_with_the_run_session():
    cmd = _tr(session=99).from_array([1.0, 2.0, 3.0], current_step=41)
    assert (cmd.session, cmd.step, list(cmd.effort), cmd.bad) == (99, 41, [1.0, 2.0, 3.0], False)


@pytest.mark.parametrize("k", [0, 1, 17, 123456])
def test_a_joint_state_answers_the_step_of_its_stamp_by_name_in_any_order(k):
    stamp = int(round(k * DT * 1e9))
    cmd = _tr().from_joint_state(["active_joint_3", "active_joint_1", "active_joint_2"],
                                 [3.0, 1.0, 2.0], stamp)
    assert cmd.step == k and list(cmd.effort) == [1.0, 2.0, 3.0] and not cmd.bad


def test_the_other_joints_of_the_robot_are_ignored():
    names = list(OTHER) + list(ACT)
    cmd = _tr().from_joint_state(names, [9.0] * 6 + [1.0, 2.0, 3.0], 5_000_000)
    assert cmd.step == 5 and list(cmd.effort) == [1.0, 2.0, 3.0]


@pytest.mark.parametrize("names, effort, why", [
    (ACT[:2], [1.0, 2.0], "no effort for active_joint_3"),
    (ACT, [1.0, 2.0], "2 efforts for 3 names"),
    (ACT, [], "0 efforts for 3 names"),
    (ACT + ("elbow",), [1.0, 2.0, 3.0, 4.0], "unknown joint(s) elbow"),
    (ACT + ("active_joint_1",), [1.0, 2.0, 3.0, 4.0], "joint(s) named twice: active_joint_1"),
])
def test_a_bad_joint_state_is_a_bad_command_with_its_reason(names, effort, why):
    cmd = _tr().from_joint_state(list(names), effort, 3_000_000)
    assert cmd.bad and cmd.why == why and cmd.effort is None and cmd.step == 3


def test_the_arbiter_judges_translated_commands_as_torque_commands():
    counters = CommandCounters()
    arb = CommandArbiter(counters, session=7)
    tr = _tr(session=arb.session)
    ok = tr.from_joint_state(list(ACT), [1.0, 2.0, 3.0], 10_000_000)
    assert arb.judge(ok.session, ok.step, 10, True) is Verdict.CURRENT
    np.testing.assert_array_equal(arb.torque(ok.effort).applied(), [1.0, 2.0, 3.0])
    old = tr.from_joint_state(list(ACT), [1.0, 2.0, 3.0], 9_000_000)
    assert arb.judge(old.session, old.step, 10, True) is Verdict.STALE
    new = tr.from_joint_state(list(ACT), [1.0, 2.0, 3.0], 11_000_000)
    assert arb.judge(new.session, new.step, 10, True) is Verdict.FUTURE
    nan = tr.from_array([1.0, float("nan"), 3.0], 10)
    assert not arb.torque(nan.effort).ok and arb.torque(tr.from_array([1.0], 10).effort).why \
        == "1 values instead of 3"
    assert (counters.stale_commands, counters.rejected_commands, counters.refused_commands) \
        == (1, 3, 0)


def test_a_translator_needs_a_positive_step():
    with pytest.raises(SimError, match="dt must be > 0"):
        CommandTranslator(1, 0.0, ACT)
