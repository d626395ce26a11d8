"""StepHistory: the sample before each step and the step's result, as arrays; nothing when off."""

from types import SimpleNamespace

import numpy as np

from rrr3_sim.step_history import HISTORY_KEYS, StepHistory


def _step(k):
    before = SimpleNamespace(t=k * 1e-3, pose=np.full(3, k), pose_dot=np.full(3, -k),
                             disturbance=np.full(3, 2 * k))
    return before, SimpleNamespace(applied_torque=np.full(3, 0.5 * k), saturated=k % 2 == 1)


def test_rows_become_arrays_and_the_live_lists_grow():
    h = StepHistory(keep=True)
    rows = h.rows()
    for k in range(4):
        h.record(*_step(k))
    assert len(rows["t"]) == 4  # the live lists, no copy
    a = h.arrays()
    assert tuple(a) == HISTORY_KEYS
    np.testing.assert_array_equal(a["t"], [0.0, 1e-3, 2e-3, 3e-3])
    assert a["pose"].shape == a["applied_torque"].shape == (4, 3)
    np.testing.assert_array_equal(a["disturbance"][3], [6.0, 6.0, 6.0])
    np.testing.assert_array_equal(a["saturated"], [False, True, False, True])


def test_nothing_is_kept_when_off():
    h = StepHistory(keep=False)
    h.record(*_step(1))
    assert all(len(v) == 0 for v in h.arrays().values())
