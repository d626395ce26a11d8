"""Inverse kinematics, the Jacobian and its derivative against finite differences, the nine
joint angles and the singularity margins."""
from typing import Any

import numpy as np
import pytest
from conftest import fd1, fd2

from rrr3_model import kinematics as kin
from rrr3_model.errors import UnreachablePoseError


def test_ik_closes_the_loops(model, poses):
    for x in poses:
        theta = model.inverse_kinematics(x)
        assert np.max(np.abs(kin.loop_closure_residual(model.params, x, theta))) < 1e-14


def test_unreachable_pose_raises_not_nan(model):
    with pytest.raises(UnreachablePoseError, match="unreachable"):
        model.inverse_kinematics([3.0, 3.0, 0.0])
    with pytest.raises(UnreachablePoseError):
        model.inverse_kinematics([0.5, 0.2887, 0.0])   # centroid, phi = 0: legs too short
    with pytest.raises(UnreachablePoseError):
        model.inverse_kinematics([np.nan, 0.3, 1.0])


def _ik_fd(model, x, v, h=1e-4):
    return fd1(lambda t: model.inverse_kinematics(x + t * v), h)


def test_jacobian_matches_finite_differences_of_ik(model, poses):
    rng = np.random.default_rng(1)
    for x in poses:
        v = rng.normal(size=3) * [0.3, 0.3, 1.0]
        thd = model.jacobian(x) @ v
        fd = _ik_fd(model, x, v)
        assert np.linalg.norm(thd - fd) < 1e-6 * np.linalg.norm(fd)


def test_jacobian_dot_matches_finite_differences_along_motion(model, poses):
    rng = np.random.default_rng(2)
    for x in poses[:30]:
        v = rng.normal(size=3) * [0.3, 0.3, 1.0]
        a = rng.normal(size=3)
        # along x(t) = x + v t + a t^2/2: theta'' = J a + J_dot v
        fd = fd2(lambda t, x=x, v=v, a=a: model.inverse_kinematics(x + v * t + 0.5 * a * t * t),
                 3e-4)
        pred = model.jacobian(x) @ a + model.jacobian_dot(x, v) @ v
        assert np.linalg.norm(pred - fd) < 1e-6 * np.linalg.norm(fd)
        # J_dot itself against the central difference of J along v
        jfd = fd1(lambda t, x=x, v=v: model.jacobian(x + t * v), 1e-4)
        jd = model.jacobian_dot(x, v)
        assert np.linalg.norm(jd - jfd) < 1e-6 * np.linalg.norm(jfd)


def test_nine_joint_angles_rebuild_the_chain(model, poses):
    p = model.params
    for x in poses[:20]:
        q = model.joint_angles(x)
        theta, beta, gamma = q[:3], q[3:6], q[6:]
        link2 = theta + beta
        P = kin.elbows(p, theta) + p.l2 * np.column_stack([np.cos(link2), np.sin(link2)])
        np.testing.assert_allclose(P, kin.platform_joints(p, x), atol=1e-12)
        phi_i = link2 + gamma
        np.testing.assert_allclose(kin.wrap_angle(phi_i - x[2]
                                                  - np.array(p.platform_joint_offsets)),
                                   0.0, atol=1e-12)


def test_singularity_margins(model, poses):
    p = model.params
    for x in poses[:20]:
        m = model.singularity_margins(x)
        assert np.all((m > 0) & (m <= 1 + 1e-12))
    # walk leg 1 toward its outer boundary (stretched, |O_1 P_1| = l1 + l2): type-1 margin -> 0
    x0 = np.array(p.home_pose)
    P1 = kin.platform_joints(p, x0)[0]
    u = P1 / np.linalg.norm(P1)
    s_hi = p.l1 + p.l2 - np.linalg.norm(P1)
    near = x0.copy()
    near[:2] += u * (s_hi - 1e-7)
    assert model.singularity_margins(near)[0] < 1e-2
    assert model.singularity_margins(x0)[0] > 0.1
    beyond = x0.copy()
    beyond[:2] += u * (s_hi + 1e-6)
    with pytest.raises(UnreachablePoseError):
        model.jacobian(beyond)


def test_type2_margin_vanishes_where_A_is_singular(model):
    p = model.params
    # a platform rotated so that all three passive links point through its centre is a classical
    # type-2 singularity: scan phi for a sign change of det A at a reachable centre and check the
    # margin
    x0 = np.array(p.home_pose)
    phis = np.linspace(-np.pi, np.pi, 1201)
    dets: Any = []
    mar: Any = []
    for ph in phis:
        try:
            A, _ = kin.constraint_matrices(p, [x0[0], x0[1], ph])
        except UnreachablePoseError:
            dets.append(np.nan)
            mar.append(np.nan)
            continue
        dets.append(np.linalg.det(A))
        mar.append(model.singularity_margins([x0[0], x0[1], ph])[1])
    dets, mar = np.array(dets), np.array(mar)
    ok = np.isfinite(dets[:-1]) & np.isfinite(dets[1:])
    flips = np.flatnonzero(ok & (dets[:-1] * dets[1:] < 0))
    assert flips.size > 0, "no type-2 singularity found in the scan"
    assert np.min(mar[flips]) < 0.02


def test_active_angles_are_continuous_along_the_path(model):
    from rrr3_model.workspace import butterfly_path
    th = np.array([model.inverse_kinematics(x)
                   for x in butterfly_path(model.params.home_pose, np.linspace(0, 5, 2001))])
    assert np.max(np.abs(np.diff(th, axis=0))) < 0.02
