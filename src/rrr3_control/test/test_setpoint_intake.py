"""The controller's setpoint intake (rrr3_control.setpoint_intake), without ROS: stream and window
setpoints into the buffer, the counts of what is left out and the throttled warnings."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from rrr3_control.setpoint_buffer import Action, SetpointBuffer
from rrr3_control.setpoint_intake import REFUSED, SetpointIntake
from rrr3_control.setpoint_window import PlannedSetpoint
from rrr3_model.model import Rrr3Model
from rrr3_model.params import load_robot_params

MS = 1_000_000  # one millisecond [ns]


class _Logger:
    def __init__(self):
        self.lines: list[tuple[str, float]] = []

    def warning(self, text: str, throttle_duration_sec: float) -> None:
        self.lines.append((text, throttle_duration_sec))


def _stamp(ns: int):
    return SimpleNamespace(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _intake():
    robot = load_robot_params()
    log = _Logger()
    return SetpointIntake(SetpointBuffer(64), Rrr3Model(robot), 0.0, log), robot, log


def _stream(ns: int, pose) -> SimpleNamespace:
    return SimpleNamespace(header=SimpleNamespace(stamp=_stamp(ns)), pose=list(pose),
                           velocity=[0.0] * 3, acceleration=[0.0] * 3)


def _window(stamps, pose) -> SimpleNamespace:
    n = len(stamps)
    return SimpleNamespace(stamp_ns=list(stamps), pose=list(pose) * n, velocity=[0.0] * 3 * n,
                           acceleration=[0.0] * 3 * n)


def test_stream_setpoint_pairs_a_waiting_sample_and_a_late_one_is_stale():
    intake, robot, log = _intake()
    home = np.asarray(robot.home_pose, float)
    assert intake.buffer.offer_sample(1000, 1, "s1").action is Action.WAIT
    pairing = intake.stream(_stream(MS, home), None)
    assert pairing is not None and pairing.sample == "s1"
    np.testing.assert_array_equal(pairing.setpoint.pose, home)
    assert intake.stream(_stream(MS, home), last_key=1000) is None
    assert (intake.stale_setpoints, intake.rejected_setpoints) == (1, 0)
    assert intake.received["setpoints"] == 2
    assert "had been answered: dropped (1 stale setpoints so far)" in log.lines[-1][0]
    assert log.lines[-1][1] == 1.0


def test_stream_setpoint_refused_by_the_model_goes_in_as_refused():
    intake, _robot, log = _intake()
    assert intake.stream(_stream(2 * MS, [np.nan, 0.0, 0.0]), None) is None
    pairing = intake.buffer.offer_sample(2000, 2, "s2").pairing
    assert pairing is not None and pairing.setpoint is REFUSED
    assert intake.rejected_setpoints == 1
    assert log.lines[-1][0].startswith("rejected setpoint for t = 0.002000 s: ")


def test_window_counts_duplicates_stale_refused_and_out_of_order():
    intake, robot, log = _intake()
    home = list(robot.home_pose)
    assert intake.window(_window([3 * MS, 4 * MS], home), last_key=None) is None
    # 2 ms stale, 3 ms a duplicate, 6 ms before 5 ms: out of order
    got = intake.window(_window([2 * MS, 3 * MS, 6 * MS, 5 * MS], home), last_key=2000)
    assert got is None
    assert (intake.duplicate_setpoints, intake.stale_setpoints, intake.out_of_order_windows) == (
        1, 1, 1)
    assert intake.received["windows"] == 2 and intake.received["window_setpoints"] == 6
    sp = intake.buffer.offer_sample(5000, 5, "s5").pairing.setpoint
    assert isinstance(sp, PlannedSetpoint)
    assert intake.admitted(sp.setpoint(), 5 * MS) is not REFUSED
    bad = _window([7 * MS], home)
    bad.pose = [np.nan] * 3
    intake.window(bad, last_key=2000)
    assert intake.rejected_setpoints == 1
    assert "non-finite pose, velocity or acceleration in a window" in log.lines[-1][0]


def test_malformed_window_is_refused_whole():
    intake, robot, log = _intake()
    msg = _window([MS, 2 * MS], list(robot.home_pose))
    msg.pose = msg.pose[:-1]
    assert intake.window(msg, None) is None
    assert intake.rejected_windows == 1 and not intake.buffer.holds(1000)
    assert log.lines[-1][0].startswith("refused a setpoint window: ")


def test_check_ahead_gives_the_same_answers_counts_and_warnings_as_the_check_at_use():
    """The node checks the next window setpoint right after a command (check_ahead); the sample
    that uses it gets, counts and logs what the check at use gives."""
    outcomes = []
    for ahead in (False, True):
        intake, robot, log = _intake()
        home = list(robot.home_pose)
        intake.window(_window([MS, 2 * MS], home), last_key=None)
        intake.window(_window([3 * MS], [5.0, 5.0, 0.0]), last_key=None)  # finite, unreachable
        got = []
        for k in (1, 2, 3):
            if ahead:
                intake.check_ahead(intake.buffer.next_held())
                assert intake.rejected_setpoints == 0  # counted at use only
            planned = intake.buffer.offer_sample(k * 1000, k, f"s{k}").pairing.setpoint
            assert isinstance(planned, PlannedSetpoint)
            sp = intake.admitted_planned(planned, k * MS)
            got.append(None if sp is REFUSED else sp.pose.tolist())
        outcomes.append((got, intake.rejected_setpoints, [t for t, _ in log.lines]))
    assert outcomes[0] == outcomes[1]
    got, rejected, lines = outcomes[1]
    assert got[2] is None and got[0] is not None and rejected == 1
    assert "unreachable" in lines[-1]


def test_check_ahead_of_another_setpoint_is_not_used():
    intake, robot, _log = _intake()
    intake.window(_window([MS], [5.0, 5.0, 0.0]), last_key=None)
    intake.window(_window([2 * MS], list(robot.home_pose)), last_key=None)
    first = intake.buffer.next_held()
    intake.check_ahead(first)
    intake.buffer.offer_sample(1000, 1, "s1")  # sample 1 used it; sample 2 comes with its own
    planned = intake.buffer.offer_sample(2000, 2, "s2").pairing.setpoint
    assert planned is not first
    assert intake.admitted_planned(planned, 2 * MS) is not REFUSED  # its own check, not first's
    intake.check_ahead("not a planned setpoint")  # stream setpoints were checked on arrival
    assert intake.rejected_setpoints == 0
