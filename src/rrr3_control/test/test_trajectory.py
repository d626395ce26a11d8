"""Tests of the butterfly path: Eq. 33-34, analytic derivatives against finite differences, hold,
checks."""

import numpy as np
import pytest

from rrr3_control.errors import ControlConfigError, TrajectoryError
from rrr3_control.trajectory import ButterflyParams, ButterflyTrajectory, load_trajectory_params

HOME = (0.5, 0.3, 1.3)


def traj(**kw):
    return ButterflyTrajectory(load_trajectory_params(overrides={"home_pose": HOME, **kw}))


def test_equations_33_34():
    tr = traj()
    for t in (0.0, 0.37, 1.25, 4.99):
        sp = tr.setpoint(t)
        expect = [0.5 + 0.1 * np.cos(0.4 * np.pi * t), 0.3 + 0.1 * np.sin(0.8 * np.pi * t), 1.3]
        np.testing.assert_allclose(sp.pose, expect, atol=1e-15)
    # the path is closed: the end pose equals the start pose
    np.testing.assert_allclose(tr.setpoint(5.0).pose, tr.setpoint(0.0).pose, atol=1e-15)


def test_derivatives_against_finite_differences():
    tr = traj()
    h = 1e-5
    for t in np.linspace(0.01, 4.99, 37):
        sp = tr.setpoint(t)
        p_m, p_p = tr.setpoint(t - h), tr.setpoint(t + h)
        fd_v = (p_p.pose - p_m.pose) / (2 * h)
        fd_a = (p_p.velocity - p_m.velocity) / (2 * h)
        fd_a2 = (p_p.pose - 2 * sp.pose + p_m.pose) / h**2
        # central differences: truncation error A w^3 h^2 / 6 ~ 1e-10; rounding ~ 1e-16 / h
        np.testing.assert_allclose(sp.velocity, fd_v, atol=1e-9)
        np.testing.assert_allclose(sp.acceleration, fd_a, atol=1e-8)
        np.testing.assert_allclose(sp.acceleration, fd_a2, atol=1e-4)


def test_hold_after_end_and_invalid_time():
    tr = traj()
    end = tr.setpoint(5.0)
    # the paper's path is still moving at 5 s
    assert end.velocity[1] == pytest.approx(0.1 * 0.8 * np.pi)
    late = tr.setpoint(7.0)
    np.testing.assert_allclose(late.pose, end.pose, atol=1e-15)
    np.testing.assert_array_equal(late.velocity, np.zeros(3))
    np.testing.assert_array_equal(late.acceleration, np.zeros(3))
    free = traj(hold_after_end=False).setpoint(7.0)
    assert np.linalg.norm(free.velocity) > 0
    for bad in (-1e-3, np.nan, np.inf):
        with pytest.raises(TrajectoryError):
            tr.setpoint(bad)


def test_sample_shapes():
    s = traj().sample(np.linspace(0, 5, 11))
    assert s.pose.shape == s.velocity.shape == s.acceleration.shape == (11, 3)


def test_load_params_from_yaml_and_robot_home():
    from rrr3_model.params import load_robot_params

    rp = load_robot_params()
    p = load_trajectory_params(robot_params=rp)
    assert p.home_pose == tuple(float(v) for v in rp.home_pose)
    assert p.amplitude == 0.1 and p.duration == 5.0
    assert p.omega_x == pytest.approx(0.4 * np.pi) and p.omega_y == pytest.approx(0.8 * np.pi)
    q = load_trajectory_params(overrides={"home_pose": [0.4, 0.2, 1.0], "amplitude": 0.05})
    assert q.home_pose == (0.4, 0.2, 1.0) and q.amplitude == 0.05
    with pytest.raises(ControlConfigError, match="unknown"):
        load_trajectory_params(overrides={"amplitud": 0.1, "home_pose": HOME})
    with pytest.raises(ControlConfigError):
        load_trajectory_params(overrides={"home_pose": (0.5, np.nan, 1.3)})
    with pytest.raises(ControlConfigError):
        ButterflyParams(**{**q.__dict__, "home_pose": (0.5, np.nan, 1.3)})
    with pytest.raises(TypeError):  # no code defaults: trajectory.yaml is the one source
        ButterflyParams(home_pose=HOME)  # type: ignore[call-arg]  # the error tested


def test_check_path_on_the_default_home_pose():
    from rrr3_model.model import Rrr3Model
    from rrr3_model.params import load_robot_params

    rp = load_robot_params()
    model = Rrr3Model(rp)
    tr = ButterflyTrajectory(load_trajectory_params(robot_params=rp))
    res = tr.check_path(model)
    assert res.min_margin >= tr.params.check_margin
    # asking for more margin than the path has is refused with a clear message
    with pytest.raises(TrajectoryError, match="singularity margin"):
        tr.check_path(model, margin=res.min_margin + 1e-3)


def test_check_path_refuses_unreachable_path():
    from rrr3_model.model import Rrr3Model
    from rrr3_model.params import load_robot_params

    model = Rrr3Model(load_robot_params())
    # phi = 0 around the base centroid is outside the workspace (docs: paper-model notes)
    tr = ButterflyTrajectory(load_trajectory_params(overrides={"home_pose": (0.5, 0.2887, 0.0)}))
    with pytest.raises(TrajectoryError, match="not reachable|singularity margin"):
        tr.check_path(model)
