"""Mechanism geometry (rrr3_model.geometry) against the model's kinematics, to 1e-12."""

import numpy as np
import pytest

from rrr3_model import closed_form as cf
from rrr3_model import kinematics as kin
from rrr3_model.errors import UnreachablePoseError
from rrr3_model.geometry import mechanism_geometry, mechanism_geometry_series

TOL = 1e-12


def _chain_from_nine_angles(model, pose):
    """Motors -> elbows -> platform joints -> centre rebuilt from the compiled kernel's nine
    joint angles (closed_form.joint_angle_terms: theta absolute, beta and gamma relative)."""
    q9, thd = np.empty(9), np.empty(3)
    assert cf.joint_angle_terms(np.concatenate([pose, np.zeros(3)]), model.packed, q9, thd) == cf.OK
    p = model.params
    th, beta, gamma = q9[:3], q9[3:6], q9[6:]
    e = p.base_positions + p.l1 * np.column_stack([np.cos(th), np.sin(th)])
    a2 = th + beta
    pj = e + p.l2 * np.column_stack([np.cos(a2), np.sin(a2)])
    a3 = a2 + gamma
    centre = pj + p.l3 * np.column_stack([np.cos(a3), np.sin(a3)])
    return e, pj, centre, a3


def test_points_equal_the_kinematics_and_the_compiled_chain(model, poses):
    p = model.params
    for x in poses:
        g = mechanism_geometry(p, x)
        assert np.array_equal(g.motors, p.base_positions)
        assert np.max(np.abs(g.theta - model.inverse_kinematics(x))) == 0.0
        assert np.max(np.abs(g.elbows - kin.elbows(p, g.theta))) == 0.0
        assert np.max(np.abs(g.platform_joints - kin.platform_joints(p, x))) == 0.0
        e, pj, centre, a3 = _chain_from_nine_angles(model, x)
        assert np.max(np.abs(g.elbows - e)) < TOL
        assert np.max(np.abs(g.platform_joints - pj)) < TOL
        assert np.max(np.abs(centre - g.centre)) < TOL          # every leg ends at the centre
        assert (np.max(np.abs(kin.wrap_angle(a3 - g.phi - np.asarray(p.platform_joint_offsets))))
                < TOL)


def test_link_lengths_and_segments(model, poses):
    p = model.params
    for x in poses[:20]:
        g = mechanism_geometry(p, x)
        act, pas = g.active_links, g.passive_links
        assert act.shape == pas.shape == (3, 2, 2)
        assert np.max(np.abs(np.linalg.norm(act[:, 1] - act[:, 0], axis=1) - p.l1)) < TOL
        assert np.max(np.abs(np.linalg.norm(pas[:, 1] - pas[:, 0], axis=1) - p.l2)) < TOL
        r = np.linalg.norm(g.platform_joints - g.centre, axis=1)
        assert np.max(np.abs(r - p.l3)) < TOL


def test_given_theta_places_the_elbows(model, poses):
    p = model.params
    x = poses[0]
    th = model.inverse_kinematics(x) + np.array([1e-3, -2e-3, 0.0])
    g = mechanism_geometry(p, x, th)
    assert np.array_equal(g.theta, th)
    assert np.max(np.abs(g.elbows - kin.elbows(p, th))) == 0.0


def test_series_rows_equal_single_instants(model, poses):
    p = model.params
    s = mechanism_geometry_series(p, poses[:7])
    assert s.elbows.shape == s.platform_joints.shape == (7, 3, 2)
    assert s.centre.shape == (7, 2) and s.theta.shape == (7, 3) and np.shape(s.phi) == (7,)
    for k in range(7):
        g = mechanism_geometry(p, poses[k])
        assert np.array_equal(s.elbows[k], g.elbows)
        assert np.array_equal(s.platform_joints[k], g.platform_joints)


def test_unreachable_pose_raises(model):
    with pytest.raises(UnreachablePoseError):
        mechanism_geometry(model.params, [3.0, 3.0, 0.0])


def test_joint_rates_are_the_time_derivative_of_the_nine_joint_angles(model, poses):
    from conftest import fd1

    p = model.params
    rng = np.random.default_rng(5)
    for x in poses[:30]:
        v = rng.normal(size=3) * [0.3, 0.3, 1.0]
        rates = kin.joint_rates(p, x, v)
        fd = fd1(lambda t, x=x, v=v: kin.wrap_angle(kin.joint_angles(p, x + t * v)
                                                    - kin.joint_angles(p, x)), 1e-4)
        assert np.linalg.norm(rates - fd) < 1e-6 * np.linalg.norm(fd)
        thd = model.jacobian(x) @ v
        assert np.max(np.abs(kin.joint_rates(p, x, v, theta_dot=thd) - rates)) < 1e-12
