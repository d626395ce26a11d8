"""The controller's compiled per-step paths (closed_form.direct_kinematics_newton, control_terms)
against what they must compute: the direct kinematics returns the pose the inverse kinematics
started from, one of the assembly modes (found by the elimination polynomial), and raises exactly
when Newton fails or the pose leaves the seed's assembly mode; control_terms equals the NOC matrix
algebra done here with numpy (N = T J^-1, M = N^T Mtot N, ..., from the twist map) and the margins
by an SVD; both paths raise alike at the workspace boundary; compiled and interpreted agree."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import random_poses

from rrr3_model import Rrr3Model, jit, load_robot_params
from rrr3_model import dynamics as dyn
from rrr3_model import kinematics as kin
from rrr3_model.errors import (
    AssemblyModeJumpError,
    DirectKinematicsError,
    SingularityError,
    UnreachablePoseError,
)


@pytest.fixture(scope="module")
def gmodel():
    """A vertical plane, so that the gravity torque is not zero."""
    return Rrr3Model(load_robot_params(gravity=[0.0, -9.81]))


def _outcome(f):
    """(exception class or None, value)."""
    try:
        return None, f()
    except (DirectKinematicsError, UnreachablePoseError, SingularityError) as exc:
        return type(exc), None


def test_dk_returns_the_pose_from_perturbed_seeds(model, poses):
    rng = np.random.default_rng(11)
    for x in poses:
        theta = model.inverse_kinematics(x)
        for scale in (0.002, 0.02):
            seed = x + rng.normal(size=3) * np.array([1.0, 1.0, 2.0]) * scale
            for dk in (model.direct_kinematics, model.direct_kinematics_fast):
                assert np.max(np.abs(dk(theta, seed) - x)) < 1e-9


def _det_a(model, pose, theta):
    return np.linalg.det(kin.constraint_matrices(model.params, pose, theta)[0])


def test_dk_detects_failures_and_jumps(model, poses):
    """Seeds on the segment towards another assembly mode, with the default bound, a tight one
    and a tight iteration budget: without the mode check the result is one of the assembly modes
    (or Newton fails); with it, that same pose is returned exactly when det A keeps the seed's
    sign and the pose stays within max_jump of the seed (homogenised, phi scaled by l3), else
    AssemblyModeJumpError; a failed Newton fails both ways. Every outcome kind occurs."""
    seen = set()
    l3 = model.params.l3
    for x in poses[:8]:
        theta = model.inverse_kinematics(x)
        modes = model.assembly_modes(theta)
        other = next(y for y in modes if np.linalg.norm(y[:2] - x[:2]) > 1e-6
                     or abs(kin.wrap_angle(y[2] - x[2])) > 1e-6).copy()
        other[2] = x[2] + kin.wrap_angle(other[2] - x[2])
        for t in np.linspace(0.05, 0.95, 10):
            seed = x + t * (other - x)
            for kwargs in ({}, {"max_jump": 0.05}, {"max_iter": 3}):
                budget = {k: v for k, v in kwargs.items() if k == "max_iter"}
                e_free, free = _outcome(lambda theta=theta, seed=seed, budget=budget:
                                        model.direct_kinematics_fast(theta, seed,
                                                                     check_mode=False, **budget))
                e_chk, checked = _outcome(lambda theta=theta, seed=seed, kwargs=kwargs:
                                          model.direct_kinematics_fast(theta, seed, **kwargs))
                if e_free is not None:
                    assert e_free is DirectKinematicsError and e_chk is DirectKinematicsError
                    seen.add(e_free)
                    continue
                dist = np.min([np.linalg.norm(free[:2] - m[:2])
                               + abs(kin.wrap_angle(free[2] - m[2])) for m in modes])
                assert dist < 1e-9
                jump = np.linalg.norm((free - seed) * [1.0, 1.0, l3])
                stays = (np.sign(_det_a(model, seed, theta)) == np.sign(_det_a(model, free, theta))
                         and jump <= kwargs.get("max_jump", 0.1))
                if stays:
                    assert e_chk is None
                    np.testing.assert_array_equal(checked, free)
                else:
                    assert e_chk is AssemblyModeJumpError
                seen.add(e_chk)
    assert {None, AssemblyModeJumpError, DirectKinematicsError} <= seen


def test_fast_dk_reports_no_assembly_and_bad_input(model):
    bases = model.params.base_positions
    c = bases.mean(axis=0)
    # no assembly (test_direct_kinematics)
    theta = np.arctan2(c[1] - bases[:, 1], c[0] - bases[:, 0])
    home = np.asarray(model.params.home_pose)
    with pytest.raises(DirectKinematicsError, match="did not converge"):
        model.direct_kinematics(theta, home)
    with pytest.raises(DirectKinematicsError, match="did not converge") as info:
        model.direct_kinematics_fast(theta, home)
    assert not isinstance(info.value, AssemblyModeJumpError)
    good = model.inverse_kinematics(home)
    for th, seed in (([np.nan, 0.0, 0.0], home), (good, [0.0, np.inf, 0.0]), (good[:2], home)):
        with pytest.raises(DirectKinematicsError, match="3 finite numbers"):
            model.direct_kinematics_fast(th, seed)


def noc_matrix_form(p, x, xd):
    """(J, J_dot, M, c, g) at pose x (3,), x' = xd (3,) by the NOC's matrix algebra in numpy
    (A.24-A.26): N = T J^-1, N_dot theta' = T_dot x' - N J_dot x', M = N^T Mtot N,
    c = N^T Mtot N_dot theta', g = -N^T W^g, with T, T_dot x' the kernel's twist rows and J = B^-1 A
    from A, b of kinematics.constraint_matrices."""
    A, b = kin.constraint_matrices(p, x)
    J = A / b[:, None]
    Jd = kin.jacobian_dot(p, x, xd)
    T, Tb = dyn.twist_map(p, x), dyn.twist_bias(p, x, xd)
    N = T @ np.linalg.inv(J)
    Ndot_qd = Tb - N @ (Jd @ xd)
    Mt = dyn.body_mass_matrix(p)
    return J, Jd, N.T @ Mt @ N, N.T @ Mt @ Ndot_qd, -N.T @ dyn.gravity_wrench(p)


def svd_margins(p, x):
    """The two singularity margins by numpy: min |b| / (l1 l2) and sigma_min / sigma_max of A
    homogenised (rows / l2, phi column / l3)."""
    A, b = kin.constraint_matrices(p, x)
    Ah = A / p.l2
    Ah[:, 2] /= p.l3
    sv = np.linalg.svd(Ah, compute_uv=False)
    return np.array([np.min(np.abs(b)) / (p.l1 * p.l2), sv[-1] / sv[0]])


def test_control_terms_equal_the_matrix_form(gmodel):
    p = gmodel.params
    rng = np.random.default_rng(12)
    for x in random_poses(gmodel, 40, seed=5):
        xd = rng.normal(size=3) * [0.3, 0.3, 1.0]
        J, Jd, M, c, g = noc_matrix_form(p, x, xd)
        margins = svd_margins(p, x)
        for terms in (gmodel.control_terms(x, xd), gmodel.control_terms(x, theta_dot=J @ xd)):
            np.testing.assert_allclose(terms.velocity, xd, rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(terms.jacobian, J, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(terms.jacobian_dot, Jd, rtol=1e-10, atol=1e-10)
            np.testing.assert_allclose(terms.jacobian_dot_velocity, Jd @ xd, rtol=1e-10, atol=1e-10)
            np.testing.assert_allclose(terms.mass, M, rtol=1e-10, atol=1e-10)
            np.testing.assert_array_equal(terms.mass, terms.mass.T)
            np.testing.assert_allclose(terms.velocity_torque, c, rtol=1e-10, atol=1e-10)
            np.testing.assert_allclose(terms.gravity_torque, g, rtol=1e-10, atol=1e-10)
            np.testing.assert_allclose(terms.margins, margins, rtol=1e-10, atol=1e-12)
        assert np.linalg.norm(g) > 1.0 and np.linalg.norm(c) > 0.0     # the terms are exercised
        # the joint-rate input solves Eq. 1 as numpy does
        thd = rng.normal(size=3)
        np.testing.assert_allclose(gmodel.control_terms(x, theta_dot=thd).velocity,
                                   np.linalg.solve(J, thd), rtol=1e-10, atol=1e-12)


def _stretched_leg_pose(model):
    """The last float pose along +x from home at which leg 1 still reaches (fully stretched)."""
    home = np.asarray(model.params.home_pose)

    def reachable(s):
        try:
            model.inverse_kinematics(home + [s, 0.0, 0.0])
            return True
        except UnreachablePoseError:
            return False

    lo, hi = 0.0, 0.6
    assert reachable(lo) and not reachable(hi)
    for _ in range(200):                                      # bisection to adjacent floats
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (mid, hi) if reachable(mid) else (lo, mid)
    return home + [lo, 0.0, 0.0], home + [hi, 0.0, 0.0]


def test_control_terms_raise_like_numpy_at_and_beyond_the_workspace_boundary(model):
    stretched, beyond = _stretched_leg_pose(model)
    for pose, exc in ((stretched, SingularityError), (beyond, UnreachablePoseError),
                      ([3.0, 3.0, 0.0], UnreachablePoseError)):
        with pytest.raises(exc):
            kin.jacobian(model.params, pose)
        with pytest.raises(exc):
            model.control_terms(pose, np.zeros(3))
        with pytest.raises(exc):
            model.control_terms(pose, theta_dot=np.zeros(3))
    home = np.asarray(model.params.home_pose)
    with pytest.raises(ValueError, match="finite"):
        model.control_terms(home, [0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="exactly one"):
        model.control_terms(home)
    with pytest.raises(ValueError, match="exactly one"):
        model.control_terms(home, np.zeros(3), theta_dot=np.zeros(3))


_SCRIPT = r"""
import json, numpy as np
from rrr3_model import Rrr3Model, jit, load_robot_params
m = Rrr3Model(load_robot_params(gravity=[0.0, -9.81]))
home = np.asarray(m.params.home_pose)
out = {"jit": jit.JIT_ENABLED, "dk": [], "terms": []}
for k in range(5):
    x = home + 0.03 * np.array([np.sin(k), np.cos(2 * k), 3 * np.sin(3 * k)])
    out["dk"].append(m.direct_kinematics_fast(m.inverse_kinematics(x), x + 0.01).tolist())
    t = m.control_terms(x, theta_dot=[0.3 * k, -0.2, 0.5])
    out["terms"].append(np.concatenate([np.ravel(a) for a in t]).tolist())
print(json.dumps(out))
"""


def _run_both() -> tuple:
    """The results of _SCRIPT interpreted (RRR3_NO_JIT=1) and compiled, both processes at once,
    on the installed package (as the nodes and the rest of this suite import it)."""
    procs = [subprocess.Popen([sys.executable, "-c", _SCRIPT], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True,
                              env=dict(os.environ, RRR3_NO_JIT=flag))
             for flag in ("1", "0")]
    outs = []
    try:
        for p in procs:
            out, err = p.communicate(timeout=300)
            assert p.returncode == 0, err[-3000:]
            outs.append(json.loads(out.strip().splitlines()[-1]))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=30)
    return tuple(outs)


@pytest.mark.skipif(not jit.JIT_ENABLED, reason="numba not installed: only the Python path exists")
def test_jit_and_pure_python_fast_paths_agree():
    pure, comp = _run_both()
    assert pure["jit"] is False and comp["jit"] is True
    np.testing.assert_allclose(comp["dk"], pure["dk"], rtol=0, atol=1e-13)
    np.testing.assert_allclose(comp["terms"], pure["terms"], rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(np.array(comp["terms"]))) > 0.1
