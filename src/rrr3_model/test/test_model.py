"""The Rrr3Model facade: shapes of its answers, its errors, every module's __all__, and the
refusal of poses near a type 2 singularity."""
from pathlib import Path

import numpy as np
import pytest

import rrr3_model
from rrr3_model.errors import ModelError, SingularityError, UnreachablePoseError

PKG = Path(rrr3_model.__file__).parent


def test_api_shapes(model):
    x = np.array(model.params.home_pose)
    xd = np.array([0.02, -0.03, 0.1])
    assert model.inverse_kinematics(x).shape == (3,)
    assert model.jacobian(x).shape == (3, 3) and model.jacobian_dot(x, xd).shape == (3, 3)
    assert model.joint_angles(x).shape == (9,)
    assert model.singularity_margins(x).shape == (2,)
    M, c, g = model.joint_space_dynamics(x, xd)
    assert M.shape == (3, 3) and c.shape == (3,) and g.shape == (3,)
    thdd, xdd = model.forward_dynamics(x, xd, np.zeros(3))
    assert thdd.shape == (3,) and xdd.shape == (3,)
    assert model.kinetic_energy(x, xd) > 0 and model.potential_energy(x) == 0.0
    np.testing.assert_allclose(model.kinetic_energy(x, xd),
                               0.5 * (model.jacobian(x) @ xd) @ M @ (model.jacobian(x) @ xd))


def test_errors_are_model_errors(model):
    assert issubclass(UnreachablePoseError, ModelError) and issubclass(SingularityError, ModelError)
    with pytest.raises(UnreachablePoseError):
        model.joint_space_dynamics([3.0, 3.0, 0.0], np.zeros(3))
    with pytest.raises(UnreachablePoseError):
        model.forward_dynamics([3.0, 3.0, 0.0], np.zeros(3), np.zeros(3))


def test_every_module_declares_all():
    for path in PKG.glob("*.py"):
        assert "__all__" in path.read_text(), path


def _type2_pose(model):
    """A pose on a type-2 singularity (det A = 0): bisection of det A over phi at the home
    centre."""
    from scipy.optimize import brentq

    from rrr3_model import kinematics as kin
    x0, y0, _ = model.params.home_pose
    def det(ph):
        return np.linalg.det(kin.constraint_matrices(model.params, [x0, y0, ph])[0])
    phis = np.linspace(2.6, 2.9, 31)               # bracket found by the scan in test_kinematics
    d = [det(ph) for ph in phis]
    k = next(k for k in range(30) if d[k] * d[k + 1] < 0)
    return np.array([x0, y0, brentq(det, phis[k], phis[k + 1], xtol=1e-15)])


def test_joint_space_dynamics_refuses_poses_near_a_type2_singularity(model):
    from rrr3_model.model import JOINT_SPACE_MIN_MARGIN
    xs = _type2_pose(model)
    home_norm = np.linalg.norm(model.joint_space_dynamics(model.params.home_pose, np.zeros(3))[0],
                               2)
    for dphi in (1e-6, 1e-4):                     # margins ~5e-7, ~5e-5
        x = xs + [0.0, 0.0, dphi]
        assert model.singularity_margins(x)[1] < JOINT_SPACE_MIN_MARGIN
        with pytest.raises(SingularityError, match="type 2 = .* < min_margin"):
            model.joint_space_dynamics(x, np.zeros(3))
        M, _, _ = model.joint_space_dynamics(x, np.zeros(3), min_margin=0.0)   # what it hides
        assert np.linalg.norm(M, 2) > 1e6 * home_norm
    x = xs + [0.0, 0.0, 1e-2]                      # margin ~5e-3: answered, large but finite
    assert model.singularity_margins(x)[1] > JOINT_SPACE_MIN_MARGIN
    M, _, _ = model.joint_space_dynamics(x, np.zeros(3))
    assert np.all(np.isfinite(M)) and np.min(np.linalg.eigvalsh(M)) > 0.0
