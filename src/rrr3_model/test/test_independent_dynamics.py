"""An independent second formulation of the 3-RRR dynamics: constrained multibody (DAE) in
absolute coordinates, against ``Rrr3Model.forward_dynamics``.

Nothing here uses the package's kinematics or dynamics: only ``RobotParams`` (the numbers).

* Seven bodies, each with its own absolute coordinates (x_k, y_k, angle_k) of its centre of mass:
  q (21,).  Body frames: active link i from motor O_i (local (-l1/2, 0)) to elbow (l1/2, 0);
  passive link i from elbow (-l2/2, 0) to platform joint (l2/2, 0); platform centred at the pose
  point, angle = phi, joint i at local -l3 (cos off_i, sin off_i) (A.4-A.8).
* Nine revolute joints, two equations each (18): motor i pins active link i to the ground at O_i;
  elbow i pins active link i to passive link i; platform joint i pins passive link i to the
  platform. Each is Phi = r_a + R(a_a) s_a - r_b - R(a_b) s_b = 0.
* Mass matrix diag(m_k, m_k, I_k) per body (centroidal I_k: a printed 'proximal' value is moved to
  the centre of mass here by the parallel-axis theorem).
* Lagrange multipliers: [[Mbig, Phi_q^T], [Phi_q, 0]] [q''; lambda] = [Q; gamma] with
  gamma = -(Phi_q q')_q q' = sum +/- R(a) s a'^2, Q = gravity m_k g on every body and the motor
  torque tau_i on the angle of active link i (its reaction acts on the ground).
* The state comes from an own inverse kinematics (elbow = intersection of the circles |E - O_i| = l1
  and |E - P_i| = l2, on the side given by the working mode: theta_i = alpha_i + mode_i psi_i, A.1)
  and from the velocity constraint Phi_q q' = 0 solved for the 18 link velocities given the pose
  velocity.

``MultibodyRrr3`` is also used by ``rrr3_sim/test/test_plant_independent.py`` (trajectory vs Plant).
"""

import math

import numpy as np
import pytest

from rrr3_model import Rrr3Model, load_robot_params

__all__ = ["MultibodyRrr3", "random_states", "GRAVITY_CASES"]

GRAVITY_CASES = [(0.0, 0.0), (0.0, -9.81), (3.0, -9.81)]
_ROT90 = np.array([[0.0, -1.0], [1.0, 0.0]])


def _rot(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


class MultibodyRrr3:
    """The 3-RRR as 7 free planar bodies and 9 revolute joints (DAE).  Coordinates q (21,):
    body k at q[3k:3k+3] = (x, y, angle) [m, m, rad]; bodies 0-2 active links, 3-5 passive links,
    6 platform.  ``scale`` {(body, 'm' | 'I'): factor} perturbs an inertia (sanity checks)."""

    PLATFORM = 6

    def __init__(self, params, scale=None, modes=None):
        self.p = params
        self.modes = np.asarray(params.working_modes if modes is None else modes, dtype=float)
        l1, l2, l3 = params.l1, params.l2, params.l3
        m = list(params.active_link_mass) + list(params.passive_link_mass) + [params.platform_mass]
        inertia = []
        for i in range(3):
            ia = params.active_link_inertia[i]
            if params.inertia_reference_active == "proximal":       # about the motor axis
                ia -= params.active_link_mass[i] * (l1 / 2) ** 2
            inertia.append(ia)
        for i in range(3):
            ip = params.passive_link_inertia[i]
            if params.inertia_reference_passive == "proximal":      # about the elbow axis
                ip -= params.passive_link_mass[i] * (l2 / 2) ** 2
            inertia.append(ip)
        inertia.append(params.platform_inertia)
        for (k, what), f in (scale or {}).items():
            if what == "m":
                m[k] *= f
            else:
                inertia[k] *= f
        self.mass = np.array(m)
        self.inertia = np.array(inertia)
        self.Mbig = np.diag(np.column_stack([self.mass, self.mass, self.inertia]).ravel())
        g = np.asarray(params.gravity, dtype=float)
        self.Qg = np.column_stack([self.mass * g[0], self.mass * g[1], np.zeros(7)]).ravel()
        self.base = np.column_stack([params.base_x, params.base_y])
        self.off = np.asarray(params.platform_joint_offsets, dtype=float)
        # joints: (body_a, s_a, body_b, s_b); body -1 = ground, s_b then the fixed ground point
        self.joints = []
        for i in range(3):
            self.joints.append((i, np.array([-l1 / 2, 0.0]), -1, self.base[i]))            # motor
        for i in range(3):
            # elbow
            self.joints.append((i, np.array([l1 / 2, 0.0]), 3 + i, np.array([-l2 / 2, 0.0])))
        for i in range(3):
            s = -l3 * np.array([math.cos(self.off[i]), math.sin(self.off[i])])
            self.joints.append((3 + i, np.array([l2 / 2, 0.0]), self.PLATFORM, s))  # platform

    # ---- constraints --------------------------------------------------------------------------
    def _terms(self, q, qd):
        """Phi (18,), Phi_q (18, 21), gamma (18,) = -(Phi_q q')_q q'."""
        phi = np.zeros(18)
        Jq = np.zeros((18, 21))
        gam = np.zeros(18)
        for j, (a, sa, b, sb) in enumerate(self.joints):
            r = slice(2 * j, 2 * j + 2)
            for body, s, sign in ((a, sa, 1.0), (b, sb, -1.0)):
                if body < 0:
                    phi[r] -= s                     # ground point
                    continue
                x, y, ang = q[3 * body: 3 * body + 3]
                Rs = _rot(ang) @ s
                phi[r] += sign * (np.array([x, y]) + Rs)
                Jq[r, 3 * body: 3 * body + 2] += sign * np.eye(2)
                Jq[r, 3 * body + 2] += sign * (_ROT90 @ Rs)
                gam[r] += sign * Rs * qd[3 * body + 2] ** 2
        return phi, Jq, gam

    def accelerations(self, q, qd, tau, baumgarte=0.0):
        """(q'' (21,), lambda (18,)) from the KKT system; tau (3,) motor torques [N m].

        baumgarte > 0 adds -2 b Phi' - b^2 Phi to gamma (constraint stabilisation, 1/s)."""
        phi, Jq, gam = self._terms(q, qd)
        if baumgarte:
            gam = gam - 2.0 * baumgarte * (Jq @ qd) - baumgarte ** 2 * phi
        Q = self.Qg.copy()
        Q[[2, 5, 8]] += np.asarray(tau, dtype=float)
        K = np.zeros((39, 39))
        K[:21, :21] = self.Mbig
        K[:21, 21:] = Jq.T
        K[21:, :21] = Jq
        sol = np.linalg.solve(K, np.concatenate([Q, gam]))
        return sol[:21], sol[21:]

    def static_torque(self, pose):
        """Motor torques (3,) [N m] that hold the robot at rest at pose (3,) against gravity:
        0 = Q_g + S tau - Phi_q^T lambda (21 equations in tau and the 18 multipliers)."""
        q = self.coordinates(pose)
        _, Jq, _ = self._terms(q, np.zeros(21))
        S = np.zeros((21, 3))
        S[[2, 5, 8], [0, 1, 2]] = 1.0
        return np.linalg.solve(np.column_stack([S, -Jq.T]), -self.Qg)[:3]

    def inverse_dynamics(self, q, qd, theta_ddot):
        """Motor torques tau (3,) [N m] that give the active links the accelerations theta_ddot
        (3,): Mbig q'' + Phi_q^T lambda - S tau = Q_g, Phi_q q'' = gamma, S^T q'' = theta_ddot (42 x
        42)."""
        _, Jq, gam = self._terms(q, qd)
        S = np.zeros((21, 3))
        S[[2, 5, 8], [0, 1, 2]] = 1.0
        K = np.zeros((42, 42))
        K[:21, :21], K[:21, 21:39], K[:21, 39:] = self.Mbig, Jq.T, -S
        K[21:39, :21] = Jq
        K[39:, :21] = S.T
        return np.linalg.solve(K, np.concatenate([self.Qg, gam, theta_ddot]))[39:]

    def residuals(self, q, qd):
        """(max |Phi| [m], max |Phi_q q'| [m/s])."""
        phi, Jq, _ = self._terms(q, qd)
        return float(np.max(np.abs(phi))), float(np.max(np.abs(Jq @ qd)))

    # ---- state from a pose --------------------------------------------------------------------
    def elbows(self, pose):
        """(3, 2) elbows and (3, 2) platform joints for pose (3,); None if a leg cannot reach."""
        x, y, ph = pose
        l1, l2, l3 = self.p.l1, self.p.l2, self.p.l3
        E, P = np.zeros((3, 2)), np.zeros((3, 2))
        for i in range(3):
            P[i] = [x - l3 * math.cos(ph + self.off[i]), y - l3 * math.sin(ph + self.off[i])]
            d = P[i] - self.base[i]
            dist = math.hypot(*d)
            a = (l1 ** 2 - l2 ** 2 + dist ** 2) / (2 * dist)    # along O_i -> P_i
            h2 = l1 ** 2 - a ** 2
            if not h2 > 0.0:
                return None
            u = d / dist
            E[i] = self.base[i] + a * u + self.modes[i] * math.sqrt(h2) * (_ROT90 @ u)
        return E, P

    def coordinates(self, pose):
        """q (21,) at pose (3,) (own IK); None if unreachable."""
        ep = self.elbows(pose)
        if ep is None:
            return None
        E, P = ep
        q = np.zeros(21)
        for i in range(3):
            da, dp = E[i] - self.base[i], P[i] - E[i]
            q[3 * i: 3 * i + 3] = [*(0.5 * (self.base[i] + E[i])), math.atan2(da[1], da[0])]
            q[9 + 3 * i: 12 + 3 * i] = [*(0.5 * (E[i] + P[i])), math.atan2(dp[1], dp[0])]
        q[18:] = pose
        return q

    def velocities(self, q, pose_dot):
        """q' (21,) with the platform's (x', y', phi') = pose_dot and Phi_q q' = 0; also returns
        the 2-norm condition number of the 18x18 link block (inf near a type-1 singularity)."""
        _, Jq, _ = self._terms(q, np.zeros(21))
        Jd, Jp = Jq[:, :18], Jq[:, 18:]
        qd = np.zeros(21)
        qd[18:] = pose_dot
        qd[:18] = np.linalg.solve(Jd, -Jp @ np.asarray(pose_dot, dtype=float))
        return qd, float(np.linalg.cond(Jd))

    def leg_sines(self, pose):
        """(3,) |sin| of the angle between link 1 and link 2 of each leg (own IK)."""
        E, P = self.elbows(pose)
        out = np.zeros(3)
        for i in range(3):
            a, b = E[i] - self.base[i], P[i] - E[i]
            out[i] = abs(a[0] * b[1] - a[1] * b[0]) / (self.p.l1 * self.p.l2)
        return out

    def platform_condition(self, q):
        """Condition number of the 3x3 map from the platform's reaction at the three platform joints
        (type-2 measure): the direct-kinematic Jacobian rows w_i x (1, 1, moment arm)."""
        rows = []
        for i in range(3):
            a = q[9 + 3 * i + 2]
            w = np.array([math.cos(a), math.sin(a)])                    # passive link direction
            r = (_rot(q[20])
                 @ (-self.p.l3 * np.array([math.cos(self.off[i]), math.sin(self.off[i])])))
            rows.append([w[0], w[1], (r[0] * w[1] - r[1] * w[0]) / self.p.l3])
        return float(np.linalg.cond(np.array(rows)))


def random_states(mb, n, seed, home, span=(0.15, 0.15, 0.5), vel=(0.4, 0.4, 1.5), tau=10.0):
    """n well-conditioned random states (pose, pose_dot, tau) near home, by the own kinematics."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(100 * n):                      # bounded rejection sampling
        pose = np.asarray(home) + rng.uniform(-1, 1, 3) * span
        q = mb.coordinates(pose)
        if q is None or np.min(mb.leg_sines(pose)) < 0.15 or mb.platform_condition(q) > 20.0:
            continue
        out.append((pose, rng.uniform(-1, 1, 3) * vel, rng.uniform(-1, 1, 3) * tau))
        if len(out) == n:
            return out
    raise RuntimeError(f"only {len(out)} of {n} random states found")


def _compare(model, mb, states):
    """Max relative errors (theta'', pose'') of the package against the multibody DAE."""
    e_th, e_x = 0.0, 0.0
    for pose, pose_dot, tau in states:
        q = mb.coordinates(pose)
        qd, _ = mb.velocities(q, pose_dot)
        qdd, _ = mb.accelerations(q, qd, tau)
        th_ref, x_ref = qdd[[2, 5, 8]], qdd[18:]
        th, x = model.forward_dynamics(pose, pose_dot, tau)
        e_th = max(e_th, np.max(np.abs(th - th_ref)) / np.max(np.abs(th_ref)))
        e_x = max(e_x, np.max(np.abs(x - x_ref)) / np.max(np.abs(x_ref)))
    return e_th, e_x


@pytest.fixture(scope="module")
def params():
    return load_robot_params()


def test_own_state_satisfies_every_joint(params):
    mb = MultibodyRrr3(params)
    for pose, pose_dot, _ in random_states(mb, 30, 10, params.home_pose):
        q = mb.coordinates(pose)
        qd, cond = mb.velocities(q, pose_dot)
        res_q, res_v = mb.residuals(q, qd)
        assert res_q < 1e-14 and res_v < 1e-13 and cond < 1e4
        # link lengths are those of the paper: |E - O| = l1, |P - E| = l2, |C - P| = l3
        E, P = mb.elbows(pose)
        np.testing.assert_allclose(np.hypot(*(E - mb.base).T), params.l1, rtol=1e-14)
        np.testing.assert_allclose(np.hypot(*(P - E).T), params.l2, rtol=1e-14)
        np.testing.assert_allclose(np.hypot(*(P - pose[:2]).T), params.l3, rtol=1e-14)


def test_own_ik_working_mode_is_the_sign_of_a1(params):
    """theta_i - alpha_i = mode_i psi_i with psi_i in (0, pi) (A.1-A.3): the elbow is on the
    mode's side of O_i -> P_i; the packaged IK gives the same angles (mod 2 pi)."""
    model = Rrr3Model(params)
    for modes in ((1, 1, 1), (-1, 1, -1)):
        mb = MultibodyRrr3(params, modes=modes)
        pm = Rrr3Model(params.replace(working_modes=modes))
        for pose, _, _ in random_states(MultibodyRrr3(params), 10, 11, params.home_pose):
            q = mb.coordinates(pose)
            if q is None:
                continue
            E, P = mb.elbows(pose)
            d, e = P - mb.base, E - mb.base
            side = np.sign(d[:, 0] * e[:, 1] - d[:, 1] * e[:, 0])     # + : elbow left of O -> P
            np.testing.assert_array_equal(side, modes)
            diff = pm.inverse_kinematics(pose) - q[[2, 5, 8]]
            np.testing.assert_allclose(np.angle(np.exp(1j * diff)), 0.0, atol=1e-12)
    assert model.params.working_modes == params.working_modes


@pytest.mark.parametrize("gravity", GRAVITY_CASES)
def test_forward_dynamics_equals_constrained_multibody(gravity):
    params = load_robot_params(gravity=list(gravity))
    mb = MultibodyRrr3(params)
    states = random_states(mb, 60, 12, params.home_pose)
    e_th, e_x = _compare(Rrr3Model(params), mb, states)
    assert e_th < 1e-9 and e_x < 1e-9, (e_th, e_x)


def test_forward_dynamics_with_gravity_only_and_at_rest():
    """Pure gravity response from rest (no velocity terms, no torque) and pure velocity terms."""
    params = load_robot_params(gravity=[0.0, -9.81])
    mb, model = MultibodyRrr3(params), Rrr3Model(params)
    states = [(p, np.zeros(3), np.zeros(3))
              for p, _, _ in random_states(mb, 20, 13, params.home_pose)]
    assert max(_compare(model, mb, states)) < 1e-9
    params0 = load_robot_params()
    mb0, model0 = MultibodyRrr3(params0), Rrr3Model(params0)
    states = [(p, v, np.zeros(3)) for p, v, _ in random_states(mb0, 20, 14, params0.home_pose)]
    assert max(_compare(model0, mb0, states)) < 1e-9


def test_proximal_passive_inertia_reading_matches():
    params = load_robot_params(inertia_reference_passive="proximal", gravity=[0.0, -9.81])
    mb = MultibodyRrr3(params)
    assert mb.inertia[3] == pytest.approx(0.12 - 1.0 * 0.3 ** 2)
    assert max(_compare(Rrr3Model(params), mb, random_states(mb, 20, 15, params.home_pose))) < 1e-9


def test_lagrange_multipliers_are_the_joint_forces():
    """Check the multipliers physically: the motor torque tau_i must equal the moment about O_i of
    the elbow force on the active link plus its inertial moment (Euler's law for body i alone)."""
    params = load_robot_params(gravity=[0.0, -9.81])
    mb = MultibodyRrr3(params)
    for pose, pose_dot, tau in random_states(mb, 10, 16, params.home_pose):
        q = mb.coordinates(pose)
        qd, _ = mb.velocities(q, pose_dot)
        qdd, lam = mb.accelerations(q, qd, tau)
        _, Jq, _ = mb._terms(q, qd)
        # Newton-Euler of every body: Mbig q'' = Q + Q_tau - Phi_q^T lambda (reaction forces)
        Q = mb.Qg.copy()
        Q[[2, 5, 8]] += tau
        np.testing.assert_allclose(mb.Mbig @ qdd, Q - Jq.T @ lam, atol=1e-10)
        # the ground (motor) reactions close the balance of linear momentum of the whole robot
        total_force = (-lam[:6].reshape(3, 2).sum(axis=0) + mb.mass.sum()
                       * np.asarray(params.gravity))
        np.testing.assert_allclose((mb.mass[:, None] * qdd.reshape(7, 3)[:, :2]).sum(axis=0),
                                   total_force, atol=1e-10)


def test_static_holding_torque_is_the_models_gravity_term():
    """G (A.26) against the torques that keep the multibody at rest (no package kinematics)."""
    params = load_robot_params(gravity=[1.5, -9.81])
    mb, model = MultibodyRrr3(params), Rrr3Model(params)
    for pose, _, _ in random_states(mb, 20, 18, params.home_pose):
        _, _, g = model.joint_space_dynamics(pose, np.zeros(3))
        tau = mb.static_torque(pose)
        assert np.max(np.abs(g - tau)) < 1e-10 * np.max(np.abs(tau))
        thdd, xdd = model.forward_dynamics(pose, np.zeros(3), tau)      # and it really holds
        assert np.max(np.abs(thdd)) < 1e-9 and np.max(np.abs(xdd)) < 1e-9


@pytest.mark.parametrize("rate_is_joint", [False, True], ids=["pose_dot", "theta_dot"])
def test_control_terms_equal_multibody_inverse_dynamics(rate_is_joint):
    """The controller's compiled ``control_terms`` (J, J_dot x', M, c, g) against the DAE: theta'
    from the velocity constraint, tau = M theta'' + c + g from the 42 x 42 inverse dynamics."""
    params = load_robot_params(gravity=[2.0, -9.81])
    mb, model = MultibodyRrr3(params), Rrr3Model(params)
    rng = np.random.default_rng(19)
    cmax = 0.0
    for pose, pose_dot, _ in random_states(mb, 20, 19, params.home_pose):
        q = mb.coordinates(pose)
        qd, _ = mb.velocities(q, pose_dot)
        thd = qd[[2, 5, 8]]
        ct = model.control_terms(pose, theta_dot=thd) if rate_is_joint else \
            model.control_terms(pose, pose_dot)
        np.testing.assert_allclose(ct.velocity, pose_dot, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(ct.jacobian @ pose_dot, thd, rtol=1e-10, atol=1e-12)
        qdd, _ = mb.accelerations(q, qd, np.zeros(3))      # theta'' - J x'' = J_dot x' (Eq. 7)
        jdxd = qdd[[2, 5, 8]] - ct.jacobian @ qdd[18:]
        np.testing.assert_allclose(ct.jacobian_dot_velocity, jdxd, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(ct.jacobian_dot @ pose_dot, jdxd, rtol=1e-9, atol=1e-10)
        g = mb.inverse_dynamics(q, np.zeros(21), np.zeros(3))
        c = mb.inverse_dynamics(q, qd, np.zeros(3)) - g
        M = np.column_stack([mb.inverse_dynamics(q, np.zeros(21), e) - g for e in np.eye(3)])
        np.testing.assert_allclose(ct.mass, M, rtol=1e-10, atol=1e-12 * np.max(np.abs(M)))
        np.testing.assert_allclose(ct.velocity_torque, c, rtol=1e-9, atol=1e-10 * np.max(np.abs(c)))
        np.testing.assert_allclose(ct.gravity_torque, g, rtol=1e-10, atol=1e-10 * np.max(np.abs(g)))
        cmax = max(cmax, np.max(np.abs(c)))
        a = rng.normal(size=3) * 5.0
        np.testing.assert_allclose(ct.mass @ a + ct.velocity_torque + ct.gravity_torque,
                                   mb.inverse_dynamics(q, qd, a), rtol=1e-9, atol=1e-9)
    assert cmax > 1.0 and np.max(np.abs(g)) > 10.0     # velocity and gravity terms were exercised


def test_direct_kinematics_inverts_the_own_inverse_kinematics():
    """Both DK paths (numpy and compiled) recover the pose from the own IK's active angles."""
    params = load_robot_params()
    mb, model = MultibodyRrr3(params), Rrr3Model(params)
    rng = np.random.default_rng(20)
    for pose, _, _ in random_states(mb, 20, 20, params.home_pose):
        theta = mb.coordinates(pose)[[2, 5, 8]]
        seed = pose + rng.normal(size=3) * [0.005, 0.005, 0.01]
        for dk in (model.direct_kinematics, model.direct_kinematics_fast):
            np.testing.assert_allclose(dk(theta, seed), pose, atol=1e-9)


# ---- the checks can fail: a perturbed inertia, mass or working mode is detected ---------------
_PERTURBATIONS = ([((k, w), 1.001) for k in range(7) for w in ("m", "I")])


@pytest.mark.parametrize("scale", _PERTURBATIONS,
                         ids=[f"body{k}-{w}" for (k, w), _ in _PERTURBATIONS])
def test_a_perturbed_inertia_is_detected(scale):
    """Every one of the 14 inertial parameters matters: 0.1 % on one of them moves the accelerations
    by far more than the 1e-9 tolerance of the comparison above."""
    params = load_robot_params(gravity=[0.0, -9.81])
    mb = MultibodyRrr3(params, scale=dict([scale]))
    states = random_states(MultibodyRrr3(params), 20, 12, params.home_pose)
    assert max(_compare(Rrr3Model(params), mb, states)) > 1e-6


def test_a_wrong_working_mode_or_inertia_reference_is_detected():
    params = load_robot_params()
    states = random_states(MultibodyRrr3(params), 20, 17, params.home_pose)
    model = Rrr3Model(params)
    # wrong mode on leg 2: other configuration at the same pose
    mb = MultibodyRrr3(params, modes=(1, -1, 1))
    ok = [s for s in states if mb.coordinates(s[0]) is not None]
    assert len(ok) >= 5 and max(_compare(model, mb, ok)) > 1e-3
    # the model with the 'proximal' passive reading against the centroidal multibody
    prox = Rrr3Model(params.replace(inertia_reference_passive="proximal"))
    assert max(_compare(prox, MultibodyRrr3(params), states)) > 1e-3
