"""Direct kinematics: IK then DK returns the pose, no assembly and mode jumps are reported, the
assembly modes and the degree-six polynomial in tan(phi/2)."""
import numpy as np
import pytest

from rrr3_model import direct_kinematics as dkin
from rrr3_model import kinematics as kin
from rrr3_model.errors import AssemblyModeJumpError, DirectKinematicsError


def test_ik_then_dk_returns_the_pose(model, poses):
    rng = np.random.default_rng(3)
    for x in poses:
        theta = model.inverse_kinematics(x)
        seed = x + rng.normal(size=3) * [0.005, 0.005, 0.01]     # a previous-step pose
        sol = model.direct_kinematics(theta, seed)
        assert np.max(np.abs(sol - x)) < 1e-9


def test_dk_reports_no_assembly(model):
    # all three active links pointing at the base centroid: the elbows form a small triangle
    # (circumradius 0.177 m) and no platform (circumradius l3 = 0.4 m) has all joints l2 from them
    m = model
    bases = m.params.base_positions
    c = bases.mean(axis=0)
    theta = np.arctan2(c[1] - bases[:, 1], c[0] - bases[:, 0])
    assert m.assembly_modes(theta).shape == (0, 3)
    assert m.assembly_modes(theta, method="scan").shape == (0, 3)
    with pytest.raises(DirectKinematicsError, match="did not converge"):
        m.direct_kinematics(theta, m.params.home_pose)


def _det_A(model, pose, theta):
    A, _ = kin.constraint_matrices(model.params, pose, theta)
    return np.linalg.det(A)


def test_dk_detects_a_jump_to_another_assembly_mode(model, poses):
    """Seeds on the segment from the true pose x towards another assembly mode.  A returned pose
    always keeps the seed's sign of det A and lies within max_jump of it; a seed closer to x than
    to the other mode from which Newton lands on the other mode must be reported."""
    jumps = 0
    scale = np.array([1.0, 1.0, model.params.l3])
    for x in poses[:10]:
        theta = model.inverse_kinematics(x)
        others = [y for y in model.assembly_modes(theta) if np.linalg.norm(y[:2] - x[:2]) > 1e-6
                  or abs(kin.wrap_angle(y[2] - x[2])) > 1e-6]
        assert others, "expected at least two assembly modes"
        other = others[0].copy()
        other[2] = x[2] + kin.wrap_angle(other[2] - x[2])
        for t in np.linspace(0.05, 0.95, 19):
            seed = x + t * (other - x)
            sol = model.direct_kinematics(theta, seed, check_mode=False)
            lands_on_x = np.max(np.abs(sol[:2] - x[:2])) < 1e-9 and \
                abs(kin.wrap_angle(sol[2] - x[2])) < 1e-9
            try:
                checked = model.direct_kinematics(theta, seed, max_jump=0.05)
            except AssemblyModeJumpError:
                jumps += 1
                continue
            assert np.linalg.norm((checked - seed) * scale) <= 0.05
            assert np.sign(_det_A(model, checked, theta)) == np.sign(_det_A(model, seed, theta))
            assert lands_on_x or t > 0.5, f"undetected jump from seed {seed} to {sol}"
    assert jumps > 0          # the detector was exercised


def test_assembly_modes_contain_the_ik_pose_and_methods_agree(model, poses):
    counts = []
    for x in poses[:30]:
        theta = model.inverse_kinematics(x)
        poly = model.assembly_modes(theta, method="polynomial")
        scan = model.assembly_modes(theta, method="scan")
        counts.append(len(poly))
        assert 1 <= len(poly) <= 6
        d = np.hypot(np.linalg.norm(poly[:, :2] - x[:2], axis=1), kin.wrap_angle(poly[:, 2] - x[2]))
        assert np.min(d) < 1e-9
        assert poly.shape == scan.shape
        np.testing.assert_allclose(poly, scan, atol=1e-9)
        for y in poly:          # every reported mode closes the loops
            assert np.max(np.abs(kin.loop_closure_residual(model.params, y, theta))) < 1e-11
    assert max(counts) >= 2


def test_eliminated_polynomial_has_degree_six_in_tan_half_phi(model, poses):
    # g(phi) is a trigonometric polynomial of nominal degree 5; its harmonics 4 and 5 vanish
    # identically (Gosselin's degree-6 polynomial in t = tan(phi/2))
    n = 64
    phi = 2 * np.pi * np.arange(n) / n
    for x in poses[:10]:
        c = np.fft.fft(dkin.elimination_function(model.params, model.inverse_kinematics(x), phi))
        assert np.max(np.abs(c[4:n - 3])) < 1e-12 * np.max(np.abs(c))
        assert np.abs(c[3]) > 1e-6 * np.max(np.abs(c))
