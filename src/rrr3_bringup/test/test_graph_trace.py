"""graph_trace.trace_from_histories: the simulator's and the controller's histories merged by step,
the gaps of an unanswered step filled from the path and the applied torque; bad histories
refused."""
from __future__ import annotations

import numpy as np
import pytest

from rrr3_bringup.errors import CellError
from rrr3_bringup.graph_trace import trace_from_histories


class _Line:
    """A path whose setpoint at t is pose (t, 2t, 3t) and velocity (1, 2, 3)."""

    class _Sp:
        def __init__(self, t):
            self.pose = np.array([t, 2 * t, 3 * t])
            self.velocity = np.array([1.0, 2.0, 3.0])

    def setpoint(self, t):
        return self._Sp(t)


def _sim(n):
    t = np.arange(n) * 1e-3
    k = np.arange(n, dtype=float)[:, None]
    return {"t": t, "pose": k + [0.0, 0.1, 0.2], "pose_dot": np.ones((n, 3)),
            "disturbance": k * [1.0, 0.0, 0.0],
            "applied_torque": k * [0.0, 1.0, 0.0], "saturated": np.arange(n) == 2}


def _ctl(steps):
    s = np.asarray(steps, dtype=float)[:, None]
    cols = {k: s * f + [0.0, 0.0, 0.0] for k, f in (("torque", -1.0), ("pose_estimate", 10.0),
                                                    ("pose_error", 0.5),
                                                    ("velocity_error", 0.25),
                                                    ("disturbance_estimate", 3.0),
                                                    ("desired_pose", 7.0),
                                                    ("desired_velocity", 8.0))}
    m = len(steps)
    return {"step": np.asarray(steps), **cols, "saturated": np.asarray(steps) == 4,
            "near_singularity": np.asarray(steps) == 1, "singularity_margin": np.full(m, 0.6)}


def test_lockstep_histories_merge_step_by_step():
    n = 6
    tr = trace_from_histories(_sim(n), _ctl(range(n)), _Line(), "flrac_afc")
    k = np.arange(n, dtype=float)[:, None]
    np.testing.assert_array_equal(tr.torque, -k * np.ones(3))
    np.testing.assert_array_equal(tr.desired_pose, 7 * k * np.ones(3))
    np.testing.assert_array_equal(tr.estimated_pose, 10 * k * np.ones(3))
    np.testing.assert_array_equal(tr.actual_pose, _sim(n)["pose"])
    np.testing.assert_array_equal(tr.applied_torque, _sim(n)["applied_torque"])
    # simulator's or controller's
    assert tr.saturated.tolist() == [False, False, True, False, True, False]
    assert tr.near_singularity.tolist() == [False, True, False, False, False, False]
    assert tr.mode == "flrac_afc" and np.all(tr.singularity_margin == 0.6)


def test_unanswered_steps_take_the_path_and_the_applied_torque_and_nan_estimates():
    """Realtime: steps 1 and 3 unanswered; the controller also answered sample 5 (after the end)."""
    n = 5
    tr = trace_from_histories(_sim(n), _ctl([0, 2, 4, 5]), _Line(), "rac")
    for k in (1, 3):
        t = k * 1e-3
        np.testing.assert_array_equal(tr.desired_pose[k], [t, 2 * t, 3 * t])
        np.testing.assert_array_equal(tr.desired_velocity[k], [1.0, 2.0, 3.0])
        np.testing.assert_array_equal(tr.torque[k], [0.0, k, 0.0])  # what the plant applied
        assert np.all(np.isnan(tr.estimated_pose[k])) and np.all(np.isnan(tr.pose_error[k]))
        assert np.isnan(tr.singularity_margin[k])
    np.testing.assert_array_equal(tr.torque[[0, 2, 4]], [[0.0, 0.0, 0.0], [-2.0] * 3, [-4.0] * 3])
    assert tr.t.shape == (5,)


def test_an_empty_controller_history_is_the_path_and_the_applied_torque():
    tr = trace_from_histories(_sim(3), {"step": np.array([])}, _Line(), "rac")
    np.testing.assert_array_equal(tr.torque, _sim(3)["applied_torque"])
    np.testing.assert_array_equal(tr.desired_pose[2], [2e-3, 4e-3, 6e-3])


def test_histories_that_do_not_fit_are_refused():
    with pytest.raises(CellError, match="distinct"):
        trace_from_histories(_sim(4), _ctl([0, 1, 1]), _Line(), "rac")
    bad = _ctl([0, 1])
    bad["torque"] = bad["torque"][:1]
    with pytest.raises(CellError, match="torque has shape"):
        trace_from_histories(_sim(4), bad, _Line(), "rac")
