"""SampleHistory: the controller node's per-sample rows, without ROS."""

from types import SimpleNamespace

import numpy as np

from rrr3_control.sample_history import HISTORY_KEYS, SampleHistory


def _out(k: float) -> SimpleNamespace:
    v = np.full(3, k)
    return SimpleNamespace(pose_estimate=v, pose_error=v + 1, velocity_error=v + 2,
                           disturbance_estimate=v + 3, saturated=bool(k % 2),
                           near_singularity=False, singularity_margin=0.5 + k,
                           setpoint_stale=k > 0, mode="flrac_afc")


def test_off_keeps_nothing():
    h = SampleHistory(False)
    h.record(0, 0.0, [1.0, 2.0, 3.0], _out(0), None, False)
    assert all(len(v) == 0 for v in h.rows().values())


def test_rows_become_arrays_of_the_recorded_values():
    h = SampleHistory(True)
    ref = SimpleNamespace(pose=np.array([0.4, 0.3, -1.9]), velocity=np.array([0.1, 0.0, 0.2]))
    torque = [1.0, -2.0, 3.0]
    h.record(0, 0.0, torque, _out(0), None, False)
    torque[0] = 9.0  # the torque is copied when recorded
    h.record(1, 0.001, [4.0, 5.0, 6.0], _out(1), ref, True)
    a = h.arrays()
    assert set(a) == set(HISTORY_KEYS)
    assert a["step"].tolist() == [0, 1] and a["t"].tolist() == [0.0, 0.001]
    np.testing.assert_array_equal(a["torque"], [[1.0, -2.0, 3.0], [4.0, 5.0, 6.0]])
    assert np.isnan(a["desired_pose"][0]).all() and np.isnan(a["desired_velocity"][0]).all()
    np.testing.assert_array_equal(a["desired_pose"][1], ref.pose)
    np.testing.assert_array_equal(a["pose_error"][1], [2.0, 2.0, 2.0])
    assert a["setpoint_held"].tolist() == [False, True]
    assert a["saturated"].tolist() == [False, True] and a["mode"].tolist() == ["flrac_afc"] * 2
    assert len(h.rows()["step"]) == 2  # the live lists behind the arrays
