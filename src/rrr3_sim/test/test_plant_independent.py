"""The Plant (RK4 on the Cartesian NOC model) against an independent simulation: the constrained
multibody DAE of ``rrr3_model/test/test_independent_dynamics.py`` (21 absolute coordinates,
18 joint equations, Lagrange multipliers) integrated by scipy's DOP853 with Baumgarte
stabilisation, for the same zero-order-hold torque schedule."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rrr3_model import load_robot_params
from rrr3_sim.plant import Plant, load_plant_config

_SRC = Path(__file__).resolve().parents[2] / "rrr3_model" / "test" / "test_independent_dynamics.py"
_spec = importlib.util.spec_from_file_location("rrr3_independent_multibody", _SRC)
assert _spec is not None and _spec.loader is not None
_mbmod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_mbmod)
MultibodyRrr3 = _mbmod.MultibodyRrr3

DT = 1e-3
STEPS = 200                  # 0.2 s
BAUMGARTE = 20.0             # 1/s


def _wrap(a):
    return np.angle(np.exp(1j * np.asarray(a)))


def schedule(tau0):
    """Torque held over step k [N m]: a static part plus a 5 Hz drive with a phase per joint."""
    t = np.arange(STEPS) * DT
    return tau0 + 3.0 * np.sin(2 * np.pi * 5.0 * t[:, None] + np.array([0.0, 2.0, 4.0]))


def simulate_dae(mb, pose, pose_dot, taus):
    """(q (STEPS+1, 21), q' (STEPS+1, 21), max constraint residual) of the DAE under the ZOH
    taus."""
    q = mb.coordinates(pose)
    qd, _ = mb.velocities(q, pose_dot)
    y = np.concatenate([q, qd])
    Q, QD, res = [q], [qd], 0.0
    for k, tau in enumerate(taus):
        def rhs(_t, y, tau=tau):
            qdd, _ = mb.accelerations(y[:21], y[21:], tau, baumgarte=BAUMGARTE)
            return np.concatenate([y[21:], qdd])
        sol = solve_ivp(rhs, (k * DT, (k + 1) * DT), y, method="DOP853", rtol=1e-12, atol=1e-13)
        assert sol.success, sol.message
        y = sol.y[:, -1]
        Q.append(y[:21])
        QD.append(y[21:])
        res = max(res, *mb.residuals(y[:21], y[21:]))
    return np.array(Q), np.array(QD), res


def run_plant(robot, pose, pose_dot, taus, substeps):
    cfg = load_plant_config(dt=DT, substeps=substeps, initial_pose=tuple(pose),
                            initial_velocity=tuple(pose_dot), disturbance={"model": "none"})
    pl = Plant(config=cfg, robot=robot)
    out = [pl.sensors()]
    for tau in taus:
        pl.step(tau)
        out.append(pl.sensors())
    return out


def _errors(mb, sens, Q, QD, taus):
    """Max abs errors: pose [m, rad], pose_dot, joint angles (9) [rad], joint velocities, joint
    accelerations at the step ends [rad/s^2] (the DAE's with the torque of the step just done)."""
    e = dict(pose=0.0, pose_dot=0.0, angles=0.0, joint_vel=0.0, joint_acc=0.0)
    off = np.asarray(mb.p.platform_joint_offsets)
    for k, s in enumerate(sens):
        q, qd = Q[k], QD[k]
        e["pose"] = max(e["pose"], np.max(np.abs(s.pose - q[18:])))
        e["pose_dot"] = max(e["pose_dot"], np.max(np.abs(s.pose_dot - qd[18:])))
        th, link2 = q[[2, 5, 8]], q[[11, 14, 17]]
        nine = np.concatenate([th, link2 - th, q[20] + off - link2])      # active, elbow, platform
        e["angles"] = max(e["angles"], np.max(np.abs(_wrap(s.joint_angles - nine))))
        e["joint_vel"] = max(e["joint_vel"], np.max(np.abs(s.joint_velocity - qd[[2, 5, 8]])))
        if k > 0:
            qdd, _ = mb.accelerations(q, qd, taus[k - 1])
            e["joint_acc"] = max(e["joint_acc"],
                                 np.max(np.abs(s.joint_acceleration - qdd[[2, 5, 8]])))
    return e


@pytest.fixture(scope="module", params=[(0.0, 0.0), (0.0, -9.81)], ids=["horizontal", "gravity"])
def case(request):
    robot = load_robot_params(gravity=list(request.param))
    mb = MultibodyRrr3(robot)
    pose = np.asarray(robot.home_pose) + [0.05, -0.03, 0.05]  # a generic pose (margins 0.91, 0.71)
    pose_dot = np.array([0.0, 0.08 * math.pi, 0.3])  # the butterfly's start velocity + a spin
    taus = schedule(mb.static_torque(pose))
    Q, QD, res = simulate_dae(mb, pose, pose_dot, taus)
    return robot, mb, pose, pose_dot, taus, Q, QD, res


def test_plant_trajectory_equals_the_multibody_dae(case):
    robot, mb, pose, pose_dot, taus, Q, QD, res = case
    assert res < 1e-10                                     # the DAE stayed on its constraints
    assert np.linalg.norm(Q[-1, 18:20] - Q[0, 18:20]) > 0.02    # it really moved (> 2 cm)
    e1 = _errors(mb, run_plant(robot, pose, pose_dot, taus, 1), Q, QD, taus)
    e4 = _errors(mb, run_plant(robot, pose, pose_dot, taus, 4), Q, QD, taus)
    for e in (e1, e4):      # measured: 1e-13 m, 5e-13 rad, 1e-11 rad/s^2 at most (RK4 error)
        assert e["pose"] < 1e-11 and e["angles"] < 1e-11 and e["pose_dot"] < 1e-10, e
        assert e["joint_vel"] < 1e-10 and e["joint_acc"] < 1e-9, e


def test_the_trajectory_comparison_detects_a_perturbed_inertia(case):
    """Sanity: with the platform inertia 1 % off in the plant the same comparison fails by orders
    of magnitude (measured: pose 1.7e-6 / 8e-6, joint acceleration 5.5e-4 / 1e-3)."""
    robot, mb, pose, pose_dot, taus, Q, QD, _ = case
    wrong = robot.replace(platform_inertia=1.01 * robot.platform_inertia)
    e = _errors(mb, run_plant(wrong, pose, pose_dot, taus, 1), Q, QD, taus)
    assert e["pose"] > 1e-7 and e["joint_acc"] > 1e-5, e
