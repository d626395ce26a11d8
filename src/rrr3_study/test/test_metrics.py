"""rrr3_study.metrics against values known in closed form for constructed runs."""

import numpy as np
import pytest

from rrr3_study.errors import MetricsError, StudyError
from rrr3_study.metrics import (
    METRIC_KEYS,
    REASON_KEY,
    format_metrics_table,
    position_error_norm,
    tracking_metrics,
    wrap_angle,
)

N = 2000
DT = 1e-3


def _run(**over):
    t = np.arange(N) * DT
    des = np.zeros((N, 3))
    des[:, 0] = 0.5 + 0.1 * np.cos(0.4 * np.pi * t)
    des[:, 1] = 0.3 + 0.1 * np.sin(0.8 * np.pi * t)
    act = des.copy()
    tau = np.zeros((N, 3))
    sat = np.zeros(N, dtype=bool)
    base = dict(t=t, desired_pose=des, actual_pose=act, torque=tau, saturated=sat)
    base.update(over)
    return base


def test_constant_offset_gives_its_norm_as_rms_and_max():
    r = _run()
    r["actual_pose"] = r["desired_pose"] - np.array([0.003, 0.004, 0.0])
    m = tracking_metrics(**r)
    assert m["rms_pos_err_m"] == pytest.approx(0.005, rel=1e-12)
    assert m["max_pos_err_m"] == pytest.approx(0.005, rel=1e-12)
    assert m["rms_phi_err_rad"] == 0.0
    assert set(m) == set(METRIC_KEYS) | {REASON_KEY}
    assert m["diverged"] is False and m[REASON_KEY] == ""


def test_ramp_error_rms_is_the_continuous_value():
    # error e_x = a * k / N along x: RMS^2 = a^2 (N-1)(2N-1) / (6 N^2), max = a (N-1)/N
    a = 0.01
    r = _run()
    r["actual_pose"] = r["desired_pose"].copy()
    r["actual_pose"][:, 0] -= a * np.arange(N) / N
    m = tracking_metrics(**r)
    assert (m["rms_pos_err_m"] == pytest.approx(a * np.sqrt((N - 1) * (2 * N - 1) / (6.0 * N * N)),
                                                rel=1e-12))
    assert m["max_pos_err_m"] == pytest.approx(a * (N - 1) / N, rel=1e-12)


def test_orientation_error_is_wrapped():
    r = _run()
    r["desired_pose"][:, 2] = np.pi - 0.01
    r["actual_pose"][:, 2] = -np.pi + 0.01  # 0.02 rad apart across the cut, not 2 pi - 0.02
    m = tracking_metrics(**r)
    assert m["rms_phi_err_rad"] == pytest.approx(0.02, rel=1e-9)
    assert wrap_angle(np.array([3 * np.pi / 2]))[0] == pytest.approx(-np.pi / 2)


def test_sinusoidal_torque_peak_and_rms_per_joint():
    t = np.arange(N) * DT  # 2 s: whole periods of 5 Hz and 10 Hz
    tau = np.stack([20 * np.sin(2 * np.pi * 5 * t), -7 * np.cos(2 * np.pi * 10 * t),
                    np.full(N, 3.0)], axis=1)
    m = tracking_metrics(**_run(torque=tau))
    assert m["peak_torque_nm"] == pytest.approx([20.0, 7.0, 3.0], rel=1e-9)
    assert m["rms_torque_nm"] == pytest.approx([20 / np.sqrt(2), 7 / np.sqrt(2), 3.0], rel=1e-9)


def test_saturated_steps_counts_flags():
    sat = np.zeros(N, dtype=bool)
    sat[[3, 10, 11, 1999]] = True
    assert tracking_metrics(**_run(saturated=sat))["saturated_steps"] == 4


def test_disturbance_metrics_after_settling_only():
    t = np.arange(N) * DT
    dist = np.zeros((N, 3))
    dist[:, 0] = 20 * np.sin(50 * t)
    est = dist + np.array([1.0, 2.0, 2.0])          # |error| = 3 after settling
    est[t < 0.5] = 1e3                                # start-up transient: excluded
    m = tracking_metrics(**_run(), disturbance=dist, disturbance_estimate=est, afc=True)
    assert (m["dist_rms_nm"] == pytest.approx(np.sqrt(np.mean((20 * np.sin(50 * t)) ** 2)),
                                              rel=1e-12))
    assert m["dist_est_rms_err_nm"] == pytest.approx(3.0, rel=1e-12)
    m_no_afc = tracking_metrics(**_run(), disturbance=dist, disturbance_estimate=est, afc=False)
    assert m_no_afc["dist_est_rms_err_nm"] is None
    assert tracking_metrics(**_run())["dist_rms_nm"] is None


def test_bad_shapes_are_refused():
    r = _run()
    r["torque"] = np.zeros((N, 2))
    with pytest.raises(MetricsError, match="torque has shape"):
        tracking_metrics(**r)
    with pytest.raises(MetricsError, match="no samples") as exc:
        tracking_metrics(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)),
                         np.zeros(0, bool))
    assert isinstance(exc.value, StudyError) and isinstance(exc.value, ValueError)


def test_position_error_norm_ignores_orientation():
    a = np.array([[0.0, 0.0, 1.0]])
    b = np.array([[0.3, 0.4, -2.0]])
    assert position_error_norm(a, b)[0] == pytest.approx(0.5)


def test_the_metrics_table_shows_every_metric_in_its_unit():
    r = _run()
    r["actual_pose"] = r["desired_pose"] - np.array([0.003, 0.004, 0.002])
    r["torque"] = np.tile([1.0, -2.5, 0.125], (N, 1))
    m1 = tracking_metrics(**r)
    dist = np.zeros((N, 3))
    dist[:, 0] = 2.0
    m2 = tracking_metrics(**_run(), disturbance=dist, disturbance_estimate=dist + [0.0, 0.0, 0.25],
                          afc=True)
    text = format_metrics_table({"a/none": m1, "b/step": m2}, extra={"RTF": {"a/none": "0.50"}})
    lines = text.splitlines()
    assert len(lines) == 4 and lines[0].startswith("| run |") and lines[0].endswith("| RTF |")
    assert lines[1] == "|---" * 10 + "|"
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    # 5 mm position error, 2 mrad, per-joint torques, no saturation, no disturbance, RTF given
    assert (cells == ["a/none", "5.0000", "5.0000", "2.0000", "1.00, 2.50, 0.12",
                      "1.00, 2.50, 0.12", "0", "-", "-", "0.50"])
    cells = [c.strip() for c in lines[3].strip("|").split("|")]
    assert cells[0] == "b/step" and cells[-3:] == ["2.000", "0.250", "-"]
    assert all(line.count("|") == 11 for line in lines)


def test_divergence_verdict_in_every_metrics_dict():
    """The divergence verdict: error bound, orientation bound, saturation fraction
    (config/divergence.yaml)."""
    from rrr3_study.divergence import load_divergence_criterion

    r = _run()
    n = len(r["t"])
    r["actual_pose"] = r["desired_pose"].copy()
    r["actual_pose"][n // 2:, 0] += 0.2  # 200 mm off from the middle on
    m = tracking_metrics(**r)
    assert m["diverged"] is True and f"at step {n // 2}" in m[REASON_KEY]
    r = _run()
    r["actual_pose"] = r["desired_pose"].copy()
    r["actual_pose"][3:, 2] += 1.0
    assert "orientation" in tracking_metrics(**r)[REASON_KEY]
    crit = load_divergence_criterion({"saturation_window_steps": 10, "saturation_fraction": 0.5})
    sat = np.zeros(n, dtype=bool)
    sat[20:24] = True
    assert tracking_metrics(**_run(saturated=sat), criterion=crit)["diverged"] is False  # 4 of 10
    sat[24] = True
    m = tracking_metrics(**_run(saturated=sat), criterion=crit)
    assert (m["diverged"] is True and "5 of the last 10" in m[REASON_KEY]
            and "step 24" in m[REASON_KEY])
    for bad in ({"saturation_fraction": 1.5}, {"max_position_error_m": -1.0}, {"nope": 1},
                {"saturation_window_steps": 2.5}):
        with pytest.raises(ValueError):
            load_divergence_criterion(bad)
    table = format_metrics_table({"bad": m})
    assert table.splitlines()[-1].count("diverged") == 7


@pytest.mark.parametrize("start", [0.5, 1.2345, 0.0])
def test_rms_after_the_start_equals_numpys_over_the_later_samples(start):
    """rms_pos_err_after_m: the RMS over t_k >= start of the Cartesian error norm, against numpy
    written out on a random error; the whole-run RMS beside it is unchanged by the start."""
    rng = np.random.default_rng(7)
    r = _run()
    dxy = rng.normal(0.0, 1e-3, (N, 2)) * (1.0 + 5.0 * (r["t"] < 0.5))[:, None]  # a loud start
    r["actual_pose"] = r["desired_pose"].copy()
    r["actual_pose"][:, :2] -= dxy
    m = tracking_metrics(**r, rms_start=start)
    later = r["t"] >= start
    expect = np.sqrt(np.mean(dxy[later, 0] ** 2 + dxy[later, 1] ** 2))
    assert m["rms_pos_err_after_m"] == pytest.approx(expect, rel=1e-12)
    assert m["rms_pos_err_m"] == pytest.approx(np.sqrt(np.mean(np.sum(dxy**2, axis=1))),
                                               rel=1e-12)
    if start > 0.0:
        assert m["rms_pos_err_after_m"] < 0.5 * m["rms_pos_err_m"]  # the loud start left out


def test_rms_after_defaults_to_half_a_second_and_is_none_without_later_samples():
    from rrr3_study.metrics import RMS_AFTER_S, rms_after

    assert RMS_AFTER_S == 0.5
    r = _run()
    r["actual_pose"] = r["desired_pose"].copy()
    r["actual_pose"][: 500, 0] -= 0.01  # an error over t < 0.5 s only
    m = tracking_metrics(**r)
    assert m["rms_pos_err_after_m"] == 0.0 and m["rms_pos_err_m"] > 0.0
    assert tracking_metrics(**r, rms_start=N * DT)["rms_pos_err_after_m"] is None
    with pytest.raises(MetricsError):
        rms_after(np.zeros(3), np.zeros(4))
