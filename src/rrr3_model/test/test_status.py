"""The one closed_form status -> exception mapping (closed_form.status_error), as Rrr3Model and the
plant use it, and the one wrap_angle."""
from __future__ import annotations

import numpy as np
import pytest

from rrr3_model import closed_form as cf
from rrr3_model.errors import ModelError, SingularityError, UnreachablePoseError
from rrr3_model.kinematics import wrap_angle
from rrr3_model.model import Rrr3Model


def test_each_status_maps_to_its_exception_naming_the_pose():
    pose = np.array([0.5, 0.25, -1.0])
    assert type(cf.status_error(cf.OK, pose)) is ModelError  # callers ask only for failures
    e = cf.status_error(cf.UNREACHABLE, pose)
    assert isinstance(e, UnreachablePoseError) and str(e) == "pose [0.5, 0.25, -1.0] is unreachable"
    e = cf.status_error(cf.SINGULAR, pose, singular="is a type-1 singularity")
    assert isinstance(e, SingularityError) and str(e).endswith("is a type-1 singularity")
    e = cf.status_error(cf.BAD_INPUT, pose, bad_input="bad")
    assert type(e) is ValueError and str(e) == "bad"
    e = cf.status_error(cf.NOT_CONVERGED, pose)
    assert isinstance(e, ModelError) and "not converged" in str(e)
    assert set(cf.STATUS_NAMES) == {cf.OK, cf.UNREACHABLE, cf.SINGULAR, cf.NOT_CONVERGED,
                                    cf.ASSEMBLY_JUMP, cf.BAD_INPUT}


def test_the_model_raises_the_mapped_exceptions():
    model = Rrr3Model()
    far = np.array([5.0, 5.0, 0.0])
    with pytest.raises(UnreachablePoseError, match=r"pose \[5.0, 5.0, 0.0\] is unreachable"):
        model.control_terms(far, pose_dot=np.zeros(3))
    with pytest.raises(UnreachablePoseError, match="is unreachable"):
        model.cartesian_dynamics(far, np.zeros(3))
    with pytest.raises(UnreachablePoseError, match="is unreachable"):
        model.potential_energy(far)
    with pytest.raises(ValueError, match="control_terms: pose and rate must be finite"):
        model.control_terms(np.array([0.5, 0.3, np.nan]), pose_dot=np.zeros(3))


def test_wrap_angle_is_the_one_of_the_workspace():
    from rrr3_control import rac

    a = np.array([-7.0, -np.pi, 0.0, np.pi, 3.5, 10.0])
    w = wrap_angle(a)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    assert np.array_equal(w, (a + np.pi) % (2.0 * np.pi) - np.pi)
    assert rac.wrap_angle is wrap_angle
    e, _ = rac.tracking_errors(np.array([0.0, 0.0, 3.0]), np.zeros(3), np.array([0.0, 0.0, -3.0]),
                               np.zeros(3))
    assert e[2] == (6.0 + np.pi) % (2.0 * np.pi) - np.pi


def test_the_compiled_scalar_wrap_is_the_workspace_wrap_bit_for_bit():
    """closed_form._wrap (the compiled closed loop's, via rac.tracking_errors_kernel and
    divergence.tracking_error_kernel) gives wrap_angle's values exactly, compiled and
    interpreted."""
    from rrr3_model.closed_form import _wrap

    rng = np.random.default_rng(7)
    a = np.concatenate([rng.normal(0.0, 1.0, 20000), rng.uniform(-20.0, 20.0, 20000),
                        [-np.pi, np.pi, 3.0 * np.pi, -3.0 * np.pi, 0.0, -0.0, 1e-300]])
    w = wrap_angle(a)
    for fn in (_wrap, getattr(_wrap, "py_func", _wrap)):
        got = np.array([fn(float(v)) for v in a])
        assert np.array_equal(got, w) and np.array_equal(np.signbit(got), np.signbit(w))
