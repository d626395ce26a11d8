"""The *_aafc modes: registry, run-time switch with warm states, the published estimate,
and the fixed-IN modes untouched by the estimator's parameters."""

import numpy as np
import pytest

from rrr3_control.controllers import (
    CONTROLLERS,
    ActuatorSample,
    load_controller_config,
    make_controller,
)
from rrr3_control.trajectory import ButterflyTrajectory, load_trajectory_params

DT = 1e-3


@pytest.fixture(scope="module")
def model():
    """The packaged robot's model."""
    from rrr3_model.model import Rrr3Model

    return Rrr3Model()


@pytest.fixture(scope="module")
def traj(model):
    """The butterfly of trajectory.yaml."""
    return ButterflyTrajectory(load_trajectory_params(robot_params=model.params))


def _stream(model, traj, n, seed):
    rng = np.random.default_rng(seed)
    th0 = model.inverse_kinematics(traj.setpoint(0.0).pose)
    return [ActuatorSample(th0 + 1e-4 * rng.normal(size=3), 0.05 * rng.normal(size=3),
                           rng.normal(size=3), 5 * rng.normal(size=3)) for _ in range(n)]


def test_registry_has_the_adaptive_modes():
    """Both adaptive modes are AFC modes with the online IN; the others are not adaptive."""
    assert CONTROLLERS["flrac_aafc"] == ("fuzzy", True, True)
    assert CONTROLLERS["rac_aafc"] == ("pd", True, True)
    assert not CONTROLLERS["flrac_afc"].adaptive and not CONTROLLERS["rac"].adaptive


@pytest.mark.parametrize("pair", [("rac", "flrac_aafc"), ("flrac_aafc", "rac_afc"),
                                  ("rac_aafc", "flrac")])
def test_switch_to_and_from_aafc_keeps_warm_states(model, traj, pair):
    """Switching at step 30 gives exactly the torque, disturbance estimate and IN estimate of a
    controller that always ran the new mode on the same inputs (band opened, filter on, as in
    test_controllers' switch test)."""
    first, second = pair
    cfg = load_controller_config(overrides={"afc_cutoff_hz": 20.0, "afc_torque_band": 1e6})
    a, b = make_controller(first, model, cfg), make_controller(second, model, cfg)
    stream = _stream(model, traj, 60, 11)
    for k, s in enumerate(stream[:30]):
        a.update(k * DT, s, traj.setpoint(k * DT))
        b.update(k * DT, s, traj.setpoint(k * DT))
    a.switch_mode(second)
    for k, s in enumerate(stream[30:], start=30):
        sp = traj.setpoint(k * DT)
        oa, ob = a.update(k * DT, s, sp), b.update(k * DT, s, sp)
        np.testing.assert_array_equal(oa.torque, ob.torque)
        np.testing.assert_array_equal(oa.disturbance_estimate, ob.disturbance_estimate)
        np.testing.assert_array_equal(oa.inertia_estimate, ob.inertia_estimate)
    assert a.inertia_estimator.updates > 0  # the estimate moved: the states compared are warm


def test_fixed_modes_ignore_the_estimator_parameters(model, traj):
    """The estimator runs in every mode, but only *_aafc apply it: a fixed-IN mode's torque is the
    same to the bit whatever the aafc_* parameters."""
    stream = _stream(model, traj, 40, 3)
    for mode in ("rac", "flrac", "flrac_afc", "rac_afc"):
        outs = []
        for over in ({}, {"aafc_estimator": "rls", "aafc_contraction_margin": 0.9}):
            ctl = make_controller(mode, model, load_controller_config(overrides=over))
            outs.append([ctl.update(k * DT, s, traj.setpoint(k * DT)).torque
                         for k, s in enumerate(stream)])
        np.testing.assert_array_equal(np.array(outs[0]), np.array(outs[1]))


def test_aafc_applies_its_estimate(model, traj):
    """flrac_aafc's torque at a step is flrac_afc's with IN = the estimate published for that step
    (band opened: without filter the AFC then has no memory but the estimator's)."""
    stream = _stream(model, traj, 40, 5)
    cfg = load_controller_config(overrides={"afc_torque_band": 1e6})
    ad = make_controller("flrac_aafc", model, cfg)
    for k, s in enumerate(stream):
        out = ad.update(k * DT, s, traj.setpoint(k * DT))
    est = out.inertia_estimate
    assert est.shape == (3,) and np.all(est >= cfg.aafc_inertia_min)
    assert not np.array_equal(est, np.asarray(cfg.afc_inertia))  # it moved
    fixed = make_controller("flrac_afc", model, cfg.replace(afc_inertia=tuple(est)))
    for k, s in enumerate(stream):
        o = fixed.update(k * DT, s, traj.setpoint(k * DT))
    np.testing.assert_allclose(out.torque, o.torque, rtol=0, atol=1e-12)
