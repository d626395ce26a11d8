"""Tests of the AFC estimator (Eq. 32) and its low-pass filter, on an independent toy plant:
three coupled joints with a constant inertia matrix M, M theta'' = tau + d, exactly discretised."""

import numpy as np
import pytest

from rrr3_control.afc import ActiveForceControl, AfcParams, FirstOrderLowPass
from rrr3_control.controllers import load_controller_config
from rrr3_control.errors import ControlConfigError

DT = 1e-3
M_TRUE = np.array([[0.9, -0.3, -0.3], [-0.3, 0.9, -0.3], [-0.3, -0.3, 0.9]])  # like the robot's M


def run_toy(afc, disturbance, n_steps, kp=60.0, kd=40.0):
    """Hold theta = 0 with theta_ref'' = -kp theta - kd theta' through the AFC command.

    Returns arrays of the applied disturbance and of the AFC's estimate of it, shape (n, 3)."""
    q, v = np.array([0.01, -0.02, 0.005]), np.zeros(3)
    q_meas, a_meas = np.zeros(3), np.zeros(3)
    applied, estimated = [], []
    for k in range(n_steps):
        t = k * DT
        afc.update(q_meas, afc.nominal_torque(a_meas, mass=M_TRUE, bias=np.zeros(3)))
        a_ref = -kp * q - kd * v
        tau = afc.command(a_ref, computed_torque=M_TRUE @ a_ref)
        d = disturbance(t)
        a = np.linalg.solve(M_TRUE, tau + d)  # torque and (sampled) disturbance held over the step
        q, v = q + v * DT + 0.5 * a * DT**2, v + a * DT
        q_meas, a_meas = tau, a
        applied.append(d)
        estimated.append(afc.disturbance_estimate)
    return np.array(applied), np.array(estimated)


def afc_params(**kw) -> AfcParams:
    """AfcParams as the controller builds them: controller.yaml (the paper's IN = 0.1) plus
    overrides."""
    return load_controller_config(overrides={"afc_" + k: v for k, v in kw.items()}).afc_params()


def test_classic_estimate_converges_to_constant_disturbance():
    afc = ActiveForceControl(afc_params(inertia=(0.1, 0.1, 0.1)), DT)
    d0 = np.array([5.0, -3.0, 1.0])
    applied, est = run_toy(afc, lambda _t: d0, 10000)
    # the error of the estimate is (M - IN) theta'' of the last step; the slow closed-loop pole
    # (about Kp/Kd = 1.5 1/s) leaves exp(-15) of the start-up transient after 10 s
    np.testing.assert_allclose(est[-1], d0, atol=1e-5)
    assert np.max(np.abs(est[:5] - d0)) > 0.5  # it did start from zero


def test_classic_estimate_follows_slow_disturbance():
    afc = ActiveForceControl(afc_params(), DT)
    def dist(t):
        return np.array([4.0 * np.sin(2.0 * t), 0.0, -2.0 * np.cos(1.0 * t)])
    applied, est = run_toy(afc, dist, 4000)
    err = np.abs(est[1000:] - applied[1000:])
    # residual: one-sample delay (|d'| dt = 8e-3 N m) plus (M - IN) theta'' of the slow response
    assert err.max() < 0.05


def test_model_based_with_exact_model_is_one_sample_late():
    afc = ActiveForceControl(afc_params(combination="model_based"), DT)
    def dist(t):
        return np.array([20.0 * np.sin(50.0 * t), 0.0, 0.0])
    applied, est = run_toy(afc, dist, 500)
    np.testing.assert_allclose(est[1:], applied[:-1], atol=1e-9)


def test_low_pass_matches_first_order_step_response():
    fc = 20.0
    lp = FirstOrderLowPass(fc, DT)
    lp(np.zeros(3))  # initialise at 0
    ys = np.array([lp(np.ones(3))[0] for _ in range(100)])
    k = np.arange(1, 101)
    np.testing.assert_allclose(ys, 1.0 - np.exp(-2 * np.pi * fc * k * DT), atol=1e-12)
    off = FirstOrderLowPass(0.0, DT)
    off(np.zeros(3))
    np.testing.assert_array_equal(off(np.full(3, 7.0)), np.full(3, 7.0))


def test_filtered_estimate_still_converges():
    afc = ActiveForceControl(afc_params(cutoff_hz=30.0), DT)
    d0 = np.array([2.0, 2.0, -4.0])
    _, est = run_toy(afc, lambda _t: d0, 10000)
    np.testing.assert_allclose(est[-1], d0, atol=1e-5)


def test_classic_estimate_error_is_the_unmodelled_inertia_term():
    """Eq. 32 with M theta'' = Q + d: d_hat = IN theta'' - Q = d - (M - IN) theta'' exactly."""
    afc = ActiveForceControl(afc_params(), DT)
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, d = rng.normal(size=3), rng.normal(size=3) * 5
        q = M_TRUE @ a - d
        afc.update(q, afc.nominal_torque(a))
        np.testing.assert_allclose(afc.disturbance_estimate, d - (M_TRUE - 0.1 * np.eye(3)) @ a,
                                   atol=1e-12)


def test_non_finite_measurement_keeps_last_estimate():
    afc = ActiveForceControl(afc_params(), DT)
    afc.update(np.array([1.0, 2.0, 3.0]), np.zeros(3))
    before = afc.tau_d_star
    afc.update(np.array([np.nan, 0.0, 0.0]), np.zeros(3))
    np.testing.assert_array_equal(afc.tau_d_star, before)
    np.testing.assert_array_equal(afc.disturbance_estimate, -before)


@pytest.mark.parametrize("kw",
                         [dict(inertia=(0.1, 0.0, 0.1)), dict(combination="series"),
                          dict(cutoff_hz=-1.0)])
def test_invalid_params(kw):
    with pytest.raises(ControlConfigError):
        afc_params(**kw)
    good = afc_params()
    assert good == AfcParams(inertia=(0.1, 0.1, 0.1), combination="classic", cutoff_hz=0.0,
                             # controller.yaml
                             torque_limit=(200.0, 200.0, 200.0), torque_band=10.0)
    with pytest.raises(ControlConfigError):
        AfcParams(**{**good.__dict__, **kw})


@pytest.mark.parametrize("kw", [dict(torque_band=-1.0), dict(torque_band=float("nan")),
                                dict(torque_limit=(200.0, 0.0, 200.0))])
def test_invalid_bounds(kw):
    good = afc_params()
    with pytest.raises(ControlConfigError):
        AfcParams(**{**good.__dict__, **kw})


def test_bounds_do_not_act_when_the_actuators_obey():
    """Q = the own last command, command inside the limit: the same numbers as Eq. 32 unbounded."""
    afc = ActiveForceControl(afc_params(), DT)
    free = ActiveForceControl(AfcParams(**{**afc_params().__dict__, "torque_limit": (1e300,) * 3}),
                              DT)
    rng = np.random.default_rng(3)
    cmd = np.zeros(3)
    for _ in range(200):
        a_meas = rng.normal(0.0, 50.0, 3)
        est = afc.update(cmd, afc.nominal_torque(a_meas), cmd)
        np.testing.assert_array_equal(est, free.update(cmd, free.nominal_torque(a_meas)))
        a_ref = rng.normal(0.0, 50.0, 3)
        tau = afc.command(a_ref)
        np.testing.assert_array_equal(tau, 0.1 * a_ref + est)
        assert np.all(np.abs(tau) < 200.0)
        cmd = tau
    assert afc.bounded_updates == 0


def test_measured_torque_held_to_the_band_around_the_own_command():
    afc = ActiveForceControl(afc_params(), DT)  # band 10 N m, limit 200 N m (controller.yaml)
    own = np.array([1.0, -2.0, 195.0])
    est = afc.update(np.array([200.0, -200.0, 200.0]), np.zeros(3), own)
    np.testing.assert_array_equal(est, [11.0, -12.0, 200.0])  # own +- band, within the limit
    assert afc.bounded_updates == 1
    # without an own command only the actuators' limit bounds Q; the estimate is bounded too
    est = afc.update(np.array([1e6, 0.0, 0.0]), np.array([-1e6, 0.0, 0.0]))
    np.testing.assert_array_equal(est, [200.0, 0.0, 0.0])


def test_command_clips_with_back_calculation():
    afc = ActiveForceControl(afc_params(), DT)
    afc.update(np.array([150.0, 0.0, 0.0]), np.zeros(3))
    tau = afc.command(np.array([1000.0, 0.0, -3000.0]))  # IN theta_ref'' = 100, -300
    # returned unclipped: the controller clips
    np.testing.assert_array_equal(tau, [250.0, 0.0, -300.0])
    # the estimate keeps only what the actuators deliver: 200 - 100 and -200 + 300
    np.testing.assert_array_equal(afc.tau_d_star, [100.0, 0.0, 100.0])
