"""NOC dynamics M, C, G: the closed-form kernel equals the matrix form, and M, the velocity terms
and the gravity agree with kinetic and potential energy; forward dynamics solves the equation of
motion."""
import numpy as np
import pytest
from conftest import fd1
from test_fast_paths import noc_matrix_form

from rrr3_model import Rrr3Model, load_robot_params
from rrr3_model import dynamics as dyn
from rrr3_model import kinematics as kin
from rrr3_model.errors import SingularityError


def butterfly(home, t):
    """Eq. 33-34 about home (3,), phi constant: poses (n, 3)."""
    t = np.asarray(t)
    return np.column_stack([home[0] + 0.1 * np.cos(0.4 * np.pi * t),
                            home[1] + 0.1 * np.sin(0.8 * np.pi * t), np.full(t.shape, home[2])])


@pytest.fixture(scope="module")
def gmodel():
    return Rrr3Model(load_robot_params(gravity=[0.0, -9.81]))


def _body_coordinates(p, pose):
    """(7, 3) [angle, x, y] of each body's centre of mass, from the kinematics only."""
    theta = kin.inverse_kinematics(p, pose)
    E = kin.elbows(p, theta)
    P = kin.platform_joints(p, pose)
    w = P - E
    out = np.zeros((7, 3))
    out[:3, 0] = theta
    out[:3, 1:] = p.base_positions + 0.5 * (E - p.base_positions)
    out[3:6, 0] = np.unwrap(np.arctan2(w[:, 1], w[:, 0]))
    out[3:6, 1:] = 0.5 * (E + P)
    out[6] = [pose[2], pose[0], pose[1]]
    return out


def _kinetic_energy_fd(p, pose, pose_dot):
    """Kinetic energy [J] from body velocities by finite differences of the kinematics."""
    pose = np.asarray(pose)
    v = fd1(lambda t: _body_coordinates(p, pose + t * pose_dot), 1e-4)
    m = np.concatenate([p.active_link_mass, p.passive_link_mass, [p.platform_mass]])
    inertia = np.concatenate([p.active_link_centroidal_inertia, p.passive_link_centroidal_inertia,
                              [p.platform_inertia]])
    return 0.5 * np.sum(inertia * v[:, 0] ** 2 + m * (v[:, 1] ** 2 + v[:, 2] ** 2))


def test_kernel_sums_equal_the_noc_matrix_form(gmodel, poses):
    """The kernel's body-by-body sums equal T^T Mtot T, T^T Mtot T_dot x', -T^T W^g formed with
    numpy from its twist rows, and the joint-space terms the N = T J^-1 algebra."""
    p = gmodel.params
    rng = np.random.default_rng(4)
    Mt, Wg = dyn.body_mass_matrix(p), dyn.gravity_wrench(p)
    for x in poses[:30]:
        xd = rng.normal(size=3) * [0.3, 0.3, 1.0]
        T, Tb = dyn.twist_map(p, x), dyn.twist_bias(p, x, xd)
        for a, b in zip(gmodel.cartesian_dynamics(x, xd), (T.T @ Mt @ T, T.T @ Mt @ Tb, -T.T @ Wg),
                        strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
        for a, b in zip(dyn.cartesian_dynamics_noc(p, x, xd), gmodel.cartesian_dynamics(x, xd),
                        strict=True):
            np.testing.assert_array_equal(a, b)
        _, _, M, c, g = noc_matrix_form(p, x, xd)
        for a, b in zip(gmodel.joint_space_dynamics(x, xd), (M, c, g), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10)
        for a, b in zip(dyn.joint_space_dynamics_noc(p, x, xd),
                        gmodel.joint_space_dynamics(x, xd), strict=True):
            np.testing.assert_array_equal(a, b)


def test_twist_map_is_the_velocity_of_the_bodies(gmodel, poses):
    """T x' equals the body velocities [omega, v_x, v_y] at the centres of mass by finite
    differences of the body positions (from the kinematics only), and T_dot x' the rate of T x'
    along x(t) = x + x' t (x'' = 0)."""
    p = gmodel.params
    rng = np.random.default_rng(7)
    for x in poses[:15]:
        xd = rng.normal(size=3) * [0.3, 0.3, 1.0]
        v_fd = fd1(lambda t, x=x, xd=xd: _body_coordinates(p, x + t * xd), 1e-4)
        v = (dyn.twist_map(p, x) @ xd).reshape(7, 3)
        assert np.max(np.abs(v - v_fd)) < 1e-9 * np.max(np.abs(v))
        tb_fd = fd1(lambda t, x=x, xd=xd: dyn.twist_map(p, x + t * xd) @ xd, 1e-4)
        tb = dyn.twist_bias(p, x, xd)
        assert np.max(np.abs(tb - tb_fd)) < 1e-9 * np.max(np.abs(tb))


def test_mass_matrix_symmetric_positive_definite_along_the_path(model):
    # joint_space_dynamics returns (M + M^T)/2, symmetric by construction; the checks that can fail
    # are on the unsymmetrised products: the kernel's Mx, J^-T Mx J^-1 and the raw NOC N^T Mtot N
    for x in butterfly(model.params.home_pose, np.linspace(0.0, 5.0, 101)):
        M, _, _ = model.joint_space_dynamics(x, np.zeros(3))
        Mx, _, _ = model.cartesian_dynamics(x, np.zeros(3))
        Jinv = np.linalg.inv(model.jacobian(x))
        M_raw = Jinv.T @ Mx @ Jinv
        _, _, M_noc, _, _ = noc_matrix_form(model.params, x, np.zeros(3))
        scale = np.max(np.abs(M_raw))
        assert np.max(np.abs(Mx - Mx.T)) < 1e-14 * np.max(np.abs(Mx))
        assert np.max(np.abs(M_raw - M_raw.T)) < 1e-12 * scale
        assert np.max(np.abs(M_noc - M_noc.T)) < 1e-12 * scale
        assert np.max(np.abs(M - M_raw)) < 1e-12 * scale     # symmetrising only removes rounding
        assert np.min(np.linalg.eigvalsh(M_noc)) > 0.0


def test_noc_mass_matrix_equals_kinetic_energy_of_the_bodies(model, poses):
    p = model.params
    for x in poses[:15]:
        M, _, _ = model.joint_space_dynamics(x, np.zeros(3))
        Jinv = np.linalg.inv(model.jacobian(x))

        def ke(qd, x=x, Jinv=Jinv):
            return _kinetic_energy_fd(p, x, Jinv @ qd)

        Mfd = np.zeros((3, 3))
        e = np.eye(3)
        for i in range(3):
            Mfd[i, i] = 2.0 * ke(e[i])
            for j in range(i):
                Mfd[i, j] = Mfd[j, i] = ke(e[i] + e[j]) - 0.5 * (Mfd[i, i] + Mfd[j, j])
        assert np.max(np.abs(M - Mfd)) < 1e-6 * np.max(np.abs(M))


def test_velocity_terms_equal_lagrange_christoffel_form(model, poses):
    # cx_i = sum_j (dMx_ij/dx . x') x'_j - 1/2 x'^T dMx/dx_i x'  (Lagrange), against the NOC cx
    rng = np.random.default_rng(5)

    def Mx(y):
        return model.cartesian_dynamics(y, np.zeros(3))[0]

    for x in poses[:15]:
        xd = rng.normal(size=3) * [0.3, 0.3, 1.0]
        dM = [fd1(lambda t, x=x, e=e: Mx(x + t * e), 1e-4) for e in np.eye(3)]     # dMx/dx_k
        Mdot = sum(dM[k] * xd[k] for k in range(3))
        c_lag = Mdot @ xd - 0.5 * np.array([xd @ dM[i] @ xd for i in range(3)])
        _, cx, _ = model.cartesian_dynamics(x, xd)
        assert np.linalg.norm(cx - c_lag) < 1e-6 * np.linalg.norm(cx)


def test_gravity_is_the_gradient_of_the_potential_energy(gmodel, poses):
    for x in poses[:15]:
        _, _, gx = gmodel.cartesian_dynamics(x, np.zeros(3))
        grad = np.array([fd1(lambda t, x=x, e=e: gmodel.potential_energy(x + t * e), 1e-4)
                         for e in np.eye(3)])
        assert np.linalg.norm(gx - grad) < 1e-7 * np.linalg.norm(gx)
        # joint space: G = dV/dtheta = J^-T dV/dx
        _, _, g = gmodel.joint_space_dynamics(x, np.zeros(3))
        np.testing.assert_allclose(gmodel.jacobian(x).T @ g, gx, rtol=1e-10, atol=1e-12)
    assert np.linalg.norm(gx) > 1.0       # gravity really is on


def test_forward_dynamics_satisfies_the_equation_of_motion(gmodel, poses):
    rng = np.random.default_rng(6)
    for x in poses[:15]:
        xd = rng.normal(size=3) * [0.3, 0.3, 1.0]
        tau = rng.normal(size=3) * 5.0
        thdd, xdd = gmodel.forward_dynamics(x, xd, tau)
        M, c, g = gmodel.joint_space_dynamics(x, xd)
        np.testing.assert_allclose(M @ thdd + c + g, tau, rtol=1e-9, atol=1e-9)
        J, Jd = gmodel.jacobian(x), gmodel.jacobian_dot(x, xd)
        np.testing.assert_allclose(thdd, J @ xdd + Jd @ xd, rtol=1e-10, atol=1e-10)


def test_proximal_reading_of_passive_inertia_changes_M_as_documented(model):
    """'proximal' removes m (l2/2)^2 = 0.09 kg m^2 from each passive link's inertia:
    M_prox = M_cent - 0.09 sum_i n_i n_i^T, n_i the passive link's angular-rate row of N."""
    prox = Rrr3Model(load_robot_params(inertia_reference_passive="proximal"))
    dI = 1.0 * (0.5 * model.params.l2) ** 2
    rel = []
    for x in butterfly(model.params.home_pose, np.linspace(0.0, 5.0, 26)):
        Mc, _, _ = model.joint_space_dynamics(x, np.zeros(3))
        Mp, _, _ = prox.joint_space_dynamics(x, np.zeros(3))
        N = dyn.twist_map(model.params, x) @ np.linalg.inv(model.jacobian(x))
        n = N[[9, 12, 15]]                      # omega rows of the passive links
        np.testing.assert_allclose(Mp, Mc - dI * n.T @ n, atol=1e-12)
        assert np.max(np.linalg.eigvalsh(Mp - Mc)) < 1e-12      # never heavier
        rel.append(np.linalg.norm(Mp - Mc, 2) / np.linalg.norm(Mc, 2))
    assert min(rel) > 0.0


def test_potential_energy_is_defined_at_a_type1_singular_pose(gmodel):
    # leg 1 stretched: |P_1 - O_1| = l1 + l2 (J undefined); V is a function of the positions only
    p = gmodel.params
    x = np.array(p.home_pose)
    d = kin.platform_joints(p, x)[0] - p.base_positions[0]
    x[:2] += d / np.linalg.norm(d) * (p.l1 + p.l2 - np.linalg.norm(d))
    with pytest.raises(SingularityError):
        gmodel.jacobian(x)
    r = _body_coordinates(p, x)
    m = np.concatenate([p.active_link_mass, p.passive_link_mass, [p.platform_mass]])
    v_bodies = -np.sum(m * (r[:, 1:] @ np.asarray(p.gravity)))
    assert abs(v_bodies) > 1.0
    np.testing.assert_allclose(gmodel.potential_energy(x), v_bodies, rtol=1e-12)
    # and continuous: the limit from the reachable side (leg bent by ~sqrt(1e-12 m / l) rad)
    np.testing.assert_allclose(gmodel.potential_energy(x - np.r_[d / np.linalg.norm(d), 0.0]
                                                       * 1e-12),
                               v_bodies, rtol=1e-5)
