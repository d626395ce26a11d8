"""Robot parameters: the paper's values by default, overrides, validation and the packaged
robot."""
import math

import numpy as np
import pytest

from rrr3_model.errors import ParameterError
from rrr3_model.params import RobotParams, default_robot_yaml, load_robot_params


def test_defaults_are_the_papers_values():
    p = load_robot_params()
    assert (p.l1, p.l2, p.l3) == (0.4, 0.6, 0.4)
    np.testing.assert_allclose(p.base_positions, [[0.0, 0.0], [1.0, 0.0], [0.5, math.sqrt(3) / 2]])
    np.testing.assert_allclose(p.platform_joint_offsets,
                               [math.pi / 6, 5 * math.pi / 6, -math.pi / 2])
    assert p.active_link_mass == (3.0,) * 3 and p.passive_link_inertia == (0.12,) * 3
    assert p.platform_mass == 8.0 and p.platform_inertia == 0.0817
    assert p.gravity == (0.0, 0.0)
    assert default_robot_yaml().is_file()


def test_overrides_and_round_trip():
    p = load_robot_params(gravity=[0.0, -9.81])
    assert p.gravity == (0.0, -9.81)
    q = RobotParams(**p.to_dict())
    assert q == p


@pytest.mark.parametrize("bad", [dict(l1=-1.0), dict(working_modes=[1, 0, 1]),
                                 dict(gravity=[0, 0, 1]), dict(base_x=[0, 1]),
                                 dict(inertia_reference_passive="distal"), dict(nonsense=3)])
def test_invalid_parameters_raise(bad):
    with pytest.raises(ParameterError):
        load_robot_params(**bad)


def test_proximal_reading_of_active_links_is_rejected():
    # 0.04 - 3 * 0.2^2 < 0: the printed active-link value cannot be about the motor axis
    with pytest.raises(ParameterError, match="non-positive"):
        load_robot_params(inertia_reference_active="proximal")
    p = load_robot_params(inertia_reference_passive="proximal")
    np.testing.assert_allclose(p.passive_link_centroidal_inertia, 0.12 - 1.0 * 0.3 ** 2)


def test_the_packaged_robot_is_built_once_and_equals_the_packaged_file():
    """load_robot_params() without arguments is one shared, immutable object per process; it
    equals the robot read from the packaged YAML file itself, and an override still gives a new,
    validated one."""
    import dataclasses

    p = load_robot_params()
    assert load_robot_params() is p
    assert load_robot_params(default_robot_yaml()) == p
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.l1 = 1.0  # type: ignore[misc]  # the error tested
    q = load_robot_params(platform_mass=9.0)
    assert q is not p and q.platform_mass == 9.0 and p.platform_mass == 8.0
    with pytest.raises(ParameterError):
        load_robot_params(platform_mass=-1.0)
