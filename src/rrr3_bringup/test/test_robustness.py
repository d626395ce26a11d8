"""Robustness of the ROS-free closed loop (issues 8 and 11): the stray-torque burst (AFC bounds and
anti-windup), the divergence verdict, the plant's robot, sensor models."""

import numpy as np
import pytest

from rrr3_bringup.closed_loop import run_closed_loop
from rrr3_bringup.scenario import make_scenario
from rrr3_bringup.stray_burst import PAPER_BURST, StrayBurst
from rrr3_sim.errors import PlantStateError


@pytest.mark.parametrize("mode", ["flrac", "flrac_afc"])
def test_stray_burst_is_ridden_out_by_both_modes(mode):
    """10 ms of (+1e6, -1e6, +1e6) N m (clipped to 200 N m) at t = 1 s, harmonic disturbance."""
    trace, m = run_closed_loop(make_scenario(mode=mode, disturbance="harmonic", duration=2.0),
                               stray=PAPER_BURST)
    k0 = PAPER_BURST.start_step
    np.testing.assert_array_equal(trace.applied_torque[k0:k0 + 10], np.tile([200.0, -200.0, 200.0], (10, 1)))
    assert np.all(np.abs(trace.torque) <= 200.0)
    assert m["max_pos_err_m"] < 0.07  # FLRAC 63 mm, FLRAC-AFC 40 mm
    err = np.hypot(*(trace.desired_pose[-1, :2] - trace.actual_pose[-1, :2]))
    assert err < 0.01  # recovering: 7.5 mm (FLRAC), 7.0 mm (FLRAC-AFC) 1 s later


def test_stray_burst_without_the_anti_windup_band_ends_in_a_singularity():
    """The same burst with the band opened (the unbounded Eq. 32 estimate) stops the plant: the AFC
    applies the stray torque again, decaying only by 1 - IN/M per step."""
    sc = make_scenario(mode="flrac_afc", disturbance="harmonic", duration=1.4,
                       controller_overrides={"afc_torque_band": 1e6})
    with pytest.raises(PlantStateError):
        run_closed_loop(sc, stray=PAPER_BURST, stop_on_divergence=False)
    # by default the divergence monitor stops it first, with the verdict
    trace, m = run_closed_loop(sc, stray=PAPER_BURST)
    assert m["diverged"] and "position error" in m["diverged_reason"]
    assert trace.t[-1] < 1.4 - 1e-9


def test_in_08_is_diverged_and_stopped():
    """Issue 8 item 7: FLRAC-AFC with IN = 0.8 at the default home pose (time-delay estimation
    needs IN < 0.66 here): diverged, stopped, and the table says so instead of numbers."""
    from rrr3_bringup.metrics import format_metrics_table

    sc = make_scenario(mode="flrac_afc", disturbance="harmonic", controller_overrides={"afc_inertia": [0.8] * 3})
    trace, m = run_closed_loop(sc)
    assert m["diverged"] is True and "saturated" in m["diverged_reason"]
    assert len(trace.t) < 5000  # stopped
    assert int(np.count_nonzero(trace.saturated[-200:])) >= 180
    ok_trace, ok = run_closed_loop(make_scenario(mode="flrac_afc", disturbance="harmonic", duration=0.5))
    assert ok["diverged"] is False and ok["diverged_reason"] == ""
    table = format_metrics_table({"in08": m, "ok": ok})
    row = [r for r in table.splitlines() if r.startswith("| in08 ")][0]
    assert row.count("diverged") == 7 and "diverged" not in [r for r in table.splitlines() if r.startswith("| ok ")][0]


def test_stray_burst_validation_and_commands():
    b = StrayBurst(5, 2, (1.0, 2.0, 3.0))
    assert b.torque_at(4) is None and b.torque_at(7) is None
    np.testing.assert_array_equal(b.torque_at(6), [1.0, 2.0, 3.0])
    assert [t for t, _ in b.commands(0.001)] == [0.005, 0.006]
    from rrr3_bringup.errors import ScenarioError
    for bad in (dict(start_step=-1, steps=1, torque=(0, 0, 0)), dict(start_step=0, steps=0, torque=(0, 0, 0)),
                dict(start_step=0, steps=1, torque=(0, np.nan, 0))):
        with pytest.raises(ScenarioError):
            StrayBurst(**bad)
