"""Tests of the controllers: RAC error dynamics (Eq. 21), safety on garbage and near-singular input,
mode switching, registry and configuration.

The plant here is the model's forward dynamics integrated by RK4 sub-steps with the torque held over
each 1 ms control period (the closed loop of rrr3_bringup uses rrr3_sim's Plant instead)."""

from typing import Any

import numpy as np
import pytest

from rrr3_control.controllers import (
    CONTROLLERS,
    ActuatorSample,
    ControllerConfig,
    load_controller_config,
    make_controller,
)
from rrr3_control.errors import ControlConfigError, SamplePeriodError, UnknownModeError
from rrr3_control.trajectory import ButterflyTrajectory, Setpoint, load_trajectory_params

DT = 1e-3


@pytest.fixture(scope="module")
def model():
    from rrr3_model.model import Rrr3Model

    return Rrr3Model()


@pytest.fixture(scope="module")
def traj(model):
    return ButterflyTrajectory(load_trajectory_params(robot_params=model.params))


def simulate(model, ctl, traj, x0, xd0, n_steps, disturbance=lambda _t: np.zeros(3), substeps=4):
    """Closed loop at 1 kHz, torque held over each step; returns actual poses (n+1, 3), outputs."""
    x, xd = np.asarray(x0, float), np.asarray(xd0, float)
    q_meas, a_meas = np.zeros(3), np.zeros(3)
    poses, outs = [x.copy()], []
    h = DT / substeps

    def f(s, t, tau):
        _, xdd = model.forward_dynamics(s[:3], s[3:], tau + disturbance(t))
        return np.concatenate([s[3:], xdd])

    for k in range(n_steps):
        t = k * DT
        th = model.inverse_kinematics(x)
        thd = model.jacobian(x) @ xd
        out = ctl.update(t, ActuatorSample(th, thd, a_meas, q_meas), traj.setpoint(t))
        outs.append(out)
        s = np.concatenate([x, xd])
        for j in range(substeps):
            tj = t + j * h
            k1 = f(s, tj, out.torque)
            k2 = f(s + h / 2 * k1, tj + h / 2, out.torque)
            k3 = f(s + h / 2 * k2, tj + h / 2, out.torque)
            k4 = f(s + h * k3, tj + h, out.torque)
            s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x, xd = s[:3], s[3:]
        thd_new = model.jacobian(x) @ xd
        a_meas, q_meas = (thd_new - thd) / DT, out.torque
        poses.append(x.copy())
    return np.array(poses), outs


def test_rac_error_follows_eq21(model, traj):
    """A perturbed start on the exact model: e'' + Kd e' + Kp e = 0 (Eq. 21), per axis."""
    ctl = make_controller("rac", model, load_controller_config())
    sp = traj.setpoint(0.0)
    # small: the loop is linearised exactly by the model anyway
    e0 = np.array([1e-3, -0.8e-3, 2e-3])
    n = 400
    poses, _ = simulate(model, ctl, traj, sp.pose - e0, sp.velocity, n)
    t = np.arange(n + 1) * DT
    des = traj.sample(t).pose
    err = des - poses
    s1, s2 = np.roots([1.0, 40.0, 60.0])
    analytic = e0[None, :] * ((s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s2 - s1))[:, None]
    # ZOH at 1 kHz acts like a 0.5 ms delay: at most ~ (fast pole) * dt / 2 = 2 % of e0;
    # the butterfly itself adds ~1e-6 m of discretisation error
    tol = 0.01 * np.abs(e0) + 2e-6  # measured: 0.06 %, 0.56 %, 0.05 % of e0
    assert np.all(np.abs(err - analytic) <= tol[None, :]), np.max(np.abs(err - analytic) / tol,
                                                                  axis=0)
    # and the error did decay substantially (it cannot pass without the loop acting)
    assert np.all(np.abs(err[-1]) < 0.6 * np.abs(e0))


def test_pose_estimate_is_direct_kinematics_not_truth(model, traj):
    ctl = make_controller("rac", model, load_controller_config())
    sp = traj.setpoint(0.2)
    th = model.inverse_kinematics(sp.pose)
    out = ctl.update(0.2, ActuatorSample(th, np.zeros(3), np.zeros(3), np.zeros(3)), sp)
    np.testing.assert_allclose(out.pose_estimate, sp.pose, atol=1e-9)
    np.testing.assert_allclose(out.pose_error, 0.0, atol=1e-9)


@pytest.mark.parametrize("mode", sorted(CONTROLLERS))
def test_garbage_input_never_gives_non_finite_torque(model, traj, mode):
    ctl = make_controller(mode, model, load_controller_config())
    sp = traj.setpoint(0.0)
    th = model.inverse_kinematics(sp.pose)
    good = ActuatorSample(th, np.zeros(3), np.zeros(3), np.zeros(3))
    first = ctl.update(0.0, good, sp)
    assert np.all(np.isfinite(first.torque)) and first.message == ""
    bad_samples: list[Any] = [
        ActuatorSample(np.array([np.nan, 0.0, 0.0]), np.zeros(3), np.zeros(3), np.zeros(3)),
        ActuatorSample(th, np.array([np.inf, 0.0, 0.0]), np.zeros(3), np.zeros(3)),
        ActuatorSample(th[:2], np.zeros(3), np.zeros(3), np.zeros(3)),
        # no assembly near
        ActuatorSample(th + np.array([3.0, -2.0, 1.0]), np.zeros(3), np.zeros(3), np.zeros(3)),
        ActuatorSample(th, np.full(3, 1e9), np.full(3, 1e12), np.full(3, 1e12)),
        object(),
    ]
    k = 0
    for s in bad_samples:
        k += 1
        out = ctl.update(k * DT, s, sp)
        assert out.torque.shape == (3,) and np.all(np.isfinite(out.torque))
        assert np.all(np.abs(out.torque) <= np.asarray(ctl.config.torque_limit))
    assert ctl.rejected_inputs >= 3
    for bad_ref in (None, Setpoint(np.full(3, np.nan), np.zeros(3), np.zeros(3)),
                    Setpoint(sp.pose[:2], sp.velocity, sp.acceleration)):
        k += 1
        out = ctl.update(k * DT, good, bad_ref)
        assert out.setpoint_stale and np.all(np.isfinite(out.torque))
    # after garbage, a good sample gives a normal command again
    out = ctl.update((k + 1) * DT, good, sp)
    assert not out.setpoint_stale and np.all(np.isfinite(out.pose_error)) and not out.fault


def _near_stretched_pose(model, home):
    """Bisect along +x from the home pose to the reach boundary: a leg nearly stretched (type 1)."""
    from rrr3_model.errors import ModelError

    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        try:
            model.inverse_kinematics(home + [mid, 0.0, 0.0])
            lo = mid
        except ModelError:
            hi = mid
    return home + [lo, 0.0, 0.0]


@pytest.mark.parametrize("mode", sorted(CONTROLLERS))
def test_near_singularity_is_flagged_and_torque_finite(model, mode):
    home = np.asarray(model.params.home_pose, float)
    pose = _near_stretched_pose(model, home)
    margin = float(np.min(model.singularity_margins(pose)))
    assert margin < 1e-3
    ctl = make_controller(mode, model, load_controller_config())
    ctl.reset(seed_pose=pose)
    th = model.inverse_kinematics(pose)
    rng = np.random.default_rng(7)
    ref = Setpoint(pose + [0.01, 0.0, 0.0], np.zeros(3), np.zeros(3))
    for k in range(5):
        out = ctl.update(k * DT,
                         ActuatorSample(th, rng.normal(size=3), rng.normal(size=3),
                                        rng.normal(size=3)), ref)
        assert np.all(np.isfinite(out.torque))
        assert np.all(np.abs(out.torque) <= np.asarray(ctl.config.torque_limit))
        assert out.near_singularity


def test_mode_switch_torque_equals_new_law_with_warm_states(model, traj):
    """Switching rac -> flrac_afc at step N gives exactly the torque a controller that ran
    flrac_afc on the same inputs gives: no extra jump from cold estimates or filters.
    (The efforts here are random, not the commands: the AFC's anti-windup band, centred on each
    controller's own last command, is opened so that it does not act; docs/robustness.md.)"""
    cfg = load_controller_config(overrides={"afc_cutoff_hz": 20.0, "afc_torque_band": 1e6})
    a2, b = make_controller("rac", model, cfg), make_controller("flrac_afc", model, cfg)
    rng = np.random.default_rng(11)
    sp0 = traj.setpoint(0.0)
    th0 = model.inverse_kinematics(sp0.pose)
    stream = [ActuatorSample(th0 + 1e-4 * rng.normal(size=3), 0.05 * rng.normal(size=3),
                             rng.normal(size=3), 5 * rng.normal(size=3)) for _ in range(40)]
    for k, s in enumerate(stream[:30]):
        a2.update(k * DT, s, traj.setpoint(k * DT))
        b.update(k * DT, s, traj.setpoint(k * DT))
    a2.switch_mode("flrac_afc")
    for k, s in enumerate(stream[30:], start=30):
        oa, ob = a2.update(k * DT, s, traj.setpoint(k * DT)), b.update(k * DT, s,
                                                                       traj.setpoint(k * DT))
        np.testing.assert_array_equal(oa.torque, ob.torque)
        np.testing.assert_array_equal(oa.disturbance_estimate, ob.disturbance_estimate)
    assert a2.mode == "flrac_afc"


def test_unknown_mode_lists_valid_ones(model):
    with pytest.raises(UnknownModeError) as exc:
        make_controller("pid", model, load_controller_config())
    for m in CONTROLLERS:
        assert m in str(exc.value)
    ctl = make_controller("rac", model, load_controller_config())
    with pytest.raises(UnknownModeError):
        ctl.switch_mode("flrac-afc")
    assert ctl.mode == "rac"


def test_config_defaults_are_the_papers_and_validated():
    cfg = load_controller_config()
    assert cfg.kp == (60.0, 60.0, 60.0) and cfg.kd == (40.0, 40.0, 40.0)
    assert cfg.afc_inertia == (0.1, 0.1, 0.1)
    assert set(CONTROLLERS) == {"rac", "flrac", "flrac_afc", "rac_afc", "flrac_aafc", "rac_aafc"}
    with pytest.raises(ControlConfigError, match="unknown"):
        load_controller_config(overrides={"kpp": 1.0})
    with pytest.raises(ControlConfigError):
        load_controller_config(overrides={"torque_limit": (1.0, -1.0, 1.0)})
    with pytest.raises(ControlConfigError):
        cfg.replace(afc_combination="parallel")
    with pytest.raises(UnknownModeError):
        cfg.replace(mode="nope")
    assert cfg.replace(kp=50.0).kp == (50.0, 50.0, 50.0)
    # no code defaults: controller.yaml is the one source of every value
    import dataclasses

    assert all(f.default is dataclasses.MISSING for f in dataclasses.fields(ControllerConfig))
    with pytest.raises(TypeError):
        ControllerConfig(mode="rac")  # type: ignore[call-arg]  # the error tested


def test_a_rejected_sample_is_a_fault_not_a_saturation(model, traj):
    """Faults (the law did not run, the last torque is held) are flagged apart from real
    clipping."""
    ctl = make_controller("rac", model, load_controller_config())
    sp = traj.setpoint(0.0)
    th = model.inverse_kinematics(sp.pose)
    good = ActuatorSample(th, np.zeros(3), np.zeros(3), np.zeros(3))
    first = ctl.update(0.0, good, sp)
    assert not first.fault and not first.saturated and ctl.faults == 0
    out = ctl.update(DT, ActuatorSample(np.full(3, np.nan), np.zeros(3), np.zeros(3), np.zeros(3)),
                     sp)
    assert out.fault and not out.saturated and "rejected" in out.message
    np.testing.assert_array_equal(out.torque, first.torque)  # the last good torque, held
    assert ctl.faults == 1
    # a real clip: a tiny torque limit and a large tracking error
    tight = make_controller("rac", model, load_controller_config(overrides={"torque_limit": 1e-3}))
    far = Setpoint(sp.pose + [0.02, 0.0, 0.0], np.zeros(3), np.zeros(3))
    out = tight.update(0.0, good, far)
    assert out.saturated and not out.fault and np.all(np.abs(out.torque) <= 1e-3)
    assert tight.faults == 0


def _stamped_run(model, traj, cfg, times):
    ctl = make_controller("rac", model, cfg)
    sp = traj.setpoint(0.0)
    sample = ActuatorSample(model.inverse_kinematics(sp.pose), np.zeros(3), np.zeros(3),
                            np.zeros(3))
    return ctl, [ctl.update(t, sample, sp) for t in times]


def test_sample_spacing_of_the_control_period_passes_and_lost_samples_are_counted(model, traj):
    cfg = load_controller_config()
    # whole-nanosecond stamps, one 1 ns rounding
    ns = [0, 1_000_000, 2_000_000, 5_000_000, 6_000_001]
    ctl, outs = _stamped_run(model, traj, cfg, [n * 1e-9 for n in ns])
    assert ctl.lost_samples == 2
    assert "2 sample(s) lost" in outs[3].message and outs[4].message == ""


@pytest.mark.parametrize("control_period, plant_dt", [(2e-3, 1e-3), (1e-3, 1.5e-3), (1e-3, 0.5e-3)])
def test_a_plant_step_other_than_the_control_period_fails_loudly(model, traj, control_period,
                                                                 plant_dt):
    """The standalone-graph mismatch (plant.yaml dt != controller.yaml control_period) is caught at
    the second sample with both numbers in the message, instead of setpoints silently not
    pairing."""
    cfg = load_controller_config(overrides={"control_period": control_period})
    with pytest.raises(SamplePeriodError, match="control_period") as exc:
        _stamped_run(model, traj, cfg, [0.0, plant_dt, 2 * plant_dt])
    assert f"{plant_dt * 1e3:.6g} ms after" in str(exc.value)
    assert f"control_period = {control_period * 1e3:.6g} ms" in str(exc.value)
    # a configuration error: the node exits non-zero
    assert isinstance(exc.value, ControlConfigError)


def test_time_must_advance_and_reset_forgets_the_last_stamp(model, traj):
    cfg = load_controller_config()
    with pytest.raises(SamplePeriodError, match="did not advance"):
        _stamped_run(model, traj, cfg, [0.5, 0.5])
    with pytest.raises(SamplePeriodError, match="not finite"):
        _stamped_run(model, traj, cfg, [float("nan")])
    ctl, _ = _stamped_run(model, traj, cfg, [0.5, 0.501])
    ctl.reset()
    sp = traj.setpoint(0.0)
    ctl.update(0.0,
               ActuatorSample(model.inverse_kinematics(sp.pose), np.zeros(3), np.zeros(3),
                              np.zeros(3)), sp)
    assert ctl.lost_samples == 0
