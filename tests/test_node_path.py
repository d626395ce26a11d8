"""The per-step path the nodes run (``Controller.update``: one compiled ``controller_step``;
``Plant.step`` + ``Plant.sensors``: one compiled ``plant_step_sensed``) equals the reference, the
same kernels' source run interpreted step by step (``rrr3_model.jit.interpreted``: control_step,
the online IN's contraction_kernel, the RK4 step), to 1e-12 along a closed loop under the
harmonic disturbance, in every built-in mode; and the controller's direct path (float arrays)
equals its checked path (any sequence: InputChecks) exactly, faults and held setpoints included.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rrr3_control.controllers import (
    CONTROLLERS,
    STEP_OK,
    ActuatorSample,
    Controller,
    control_step,
    load_controller_config,
)
from rrr3_control.trajectory import ButterflyTrajectory, Setpoint, load_trajectory_params
from rrr3_model import closed_form as cf
from rrr3_model.jit import interpreted
from rrr3_model.model import Rrr3Model
from rrr3_sim.integrators import rk4_step_ws, rk4_work
from rrr3_sim.plant import Plant, load_plant_config
from rrr3_study.closed_loop import HARMONIC

TOL = 1e-12
STEPS = 250

#: ControlOutput's arrays compared
ARRAYS = ("torque", "pose_estimate", "velocity_estimate", "pose_error", "velocity_error",
          "disturbance_estimate", "theta_ref_dd", "inertia_estimate")


@pytest.fixture(scope="module")
def model():
    """The controller's model (the packaged robot)."""
    return Rrr3Model()


@pytest.fixture(scope="module")
def traj(model):
    """The butterfly of trajectory.yaml."""
    return ButterflyTrajectory(load_trajectory_params(robot_params=model.params))


class _ReferencePlant:
    """The plant's step and sensors from the kernels' source, interpreted: the clipping, the
    RK4 step (``rk4_step_ws``), the joint angles and the margins at the end state."""

    def __init__(self, plant: Plant):
        self.p, self.limit, self.h = plant._p, np.asarray(plant._limit), plant._h
        self.nsub = plant.config.substeps
        self.dist = plant.disturbance
        self.offsets = plant._stage_offsets
        self.s = plant._s.copy()
        self.sdot, self.thdd = plant._sdot.copy(), plant._thdd.copy()
        self.tau = np.zeros(3)
        self.d = np.asarray(plant._dist, dtype=float).copy()
        self.k, self.dt = 0, plant.config.dt

    def sensors(self) -> tuple[np.ndarray, ...]:
        """(theta, theta', theta'', Q, joint angles, pose, pose', pose'', disturbance,
        margins)."""
        q9, thd, m = np.empty(9), np.empty(3), np.empty(cf.N_MARGINS)
        assert cf.joint_angle_terms(self.s, self.p, q9, thd) == cf.OK
        assert cf.margin_terms(self.s[0], self.s[1], self.s[2], self.p, m) == cf.OK
        return (q9[:3], thd, self.thdd.copy(), self.tau.copy(), q9, self.s[:3].copy(),
                self.s[3:].copy(), self.sdot[3:].copy(), self.d.copy(), m)

    def step(self, tau_cmd: np.ndarray) -> None:
        t0 = self.k * self.dt
        dist = self.dist.sample((t0 + self.offsets).ravel()).reshape(-1, 3, 3)
        tau = np.clip(tau_cmd, -self.limit, self.limit)
        s_out = np.empty(6)
        assert interpreted(rk4_step_ws)(self.s, tau, dist, self.h, self.nsub, self.p, s_out,
                                        self.sdot, self.thdd, rk4_work()) == cf.OK
        self.s, self.tau, self.d = s_out, tau, dist[-1, 2].copy()
        self.k += 1


def _reference_update(ctl: Controller, sample: ActuatorSample, sp: Setpoint) -> dict:
    """One step of the controller's sequence from the kernels' source, interpreted, on ctl's
    parameters and state (ctl.update is never called): the online IN (InertiaEstimator.update,
    contraction_kernel interpreted), then control_step."""
    inertia = ctl.inertia_estimator.update(sample.effort, sample.acceleration)
    st, out = ctl.step_state, ctl.step_output
    status = interpreted(control_step)(
        (sample.position, sample.velocity, sample.acceleration, sample.effort),
        (sp.pose, sp.velocity, sp.acceleration), inertia, ctl.step_mode, ctl.step_params, st,
        out, ctl.step_scratch)
    assert status == STEP_OK
    _, afc, adaptive = ctl.step_mode
    return {"torque": out.torque.copy(), "pose_estimate": out.pose.copy(),
            "velocity_estimate": out.vel.copy(), "pose_error": out.e.copy(),
            "velocity_error": out.de.copy(), "theta_ref_dd": out.theta_ref_dd.copy(),
            "disturbance_estimate": -st.tau_d[1 if adaptive else 0] if afc else np.zeros(3),
            "inertia_estimate": inertia, "saturated": bool(out.codes[1]),
            "singularity_margin": float(min(out.margins[0], out.margins[1]))}


@pytest.mark.parametrize("mode", sorted(CONTROLLERS))
def test_node_path_equals_the_interpreted_reference(model, traj, mode):
    """Controller.update and Plant.step + Plant.sensors, called as the nodes call them, follow
    the reference loop (the same source interpreted, its own state) to 1e-12 over 250 steps
    with the harmonic disturbance: every output array, the sensors and the step results."""
    cfg = load_controller_config()
    ctl, ref_ctl = Controller(model, cfg, mode), Controller(model, cfg, mode)
    pcfg = load_plant_config(dt=cfg.control_period, disturbance=dict(HARMONIC))
    plant = Plant(pcfg)
    sp0 = traj.setpoint(0.0)
    plant.reset(sp0.pose, sp0.velocity)
    ref_plant = _ReferencePlant(plant)
    worst = 0.0
    for k in range(STEPS):
        t = k * cfg.control_period
        s = plant.sensors()
        got = (s.joint_position, s.joint_velocity, s.joint_acceleration, s.joint_effort,
               s.joint_angles, s.pose, s.pose_dot, s.pose_ddot, s.disturbance,
               s.singularity_margins)
        want = ref_plant.sensors()
        for a, b in zip(got, want, strict=True):
            worst = max(worst, float(np.max(np.abs(a - b))))
        sp = traj.setpoint(t)
        out = ctl.update(t, ActuatorSample(s.joint_position, s.joint_velocity,
                                           s.joint_acceleration, s.joint_effort), sp)
        ref = _reference_update(ref_ctl, ActuatorSample(*want[:4]), sp)
        assert not out.fault, out.message
        for name in ARRAYS:
            worst = max(worst, float(np.max(np.abs(getattr(out, name) - ref[name]))))
        assert out.saturated == ref["saturated"]
        assert out.singularity_margin == pytest.approx(ref["singularity_margin"], abs=TOL)
        res = plant.step(out.torque)
        ref_plant.step(ref["torque"])
        worst = max(worst, float(np.max(np.abs(res.applied_torque - ref_plant.tau))),
                    float(np.max(np.abs(res.disturbance - ref_plant.d))))
    assert worst <= TOL, f"{mode}: the node path departs from the reference by {worst:.3e}"
    # the loop moved: not a comparison of zeros
    assert float(np.max(np.abs(plant.state.pose - sp0.pose))) > 1e-3


def test_direct_path_equals_checked_path(model, traj):
    """The same stream (a NaN sample, a malformed setpoint, a missing one, a skipped stamp)
    given as float arrays (controller_step takes them as they are) and as lists (InputChecks
    converts them) gives equal ControlOutputs, field by field, and equal counters."""
    cfg = load_controller_config()
    direct, checked = Controller(model, cfg, "flrac_aafc"), Controller(model, cfg, "flrac_aafc")
    th0 = model.inverse_kinematics(traj.setpoint(0.0).pose)
    rng = np.random.default_rng(3)
    outs = []
    for k in range(40):
        t = (k + (k >= 30)) * cfg.control_period   # one sample lost before step 30
        sample = ActuatorSample(th0 + 1e-4 * rng.normal(size=3), 0.05 * rng.normal(size=3),
                                rng.normal(size=3), 5.0 * rng.normal(size=3))
        if k == 12:
            sample = dataclasses.replace(sample, velocity=np.array([0.0, np.nan, 0.0]))
        sp = traj.setpoint(t)
        if k == 20:
            sp = Setpoint(sp.pose, np.array([np.inf, 0.0, 0.0]), sp.acceleration)
        a = direct.update(t, sample, None if k == 25 else sp)
        b = checked.update(t, ActuatorSample(*(v.tolist() for v in dataclasses.astuple(sample))),
                           None if k == 25 else Setpoint(*(v.tolist() for v in sp)))
        for f in dataclasses.fields(a):
            va, vb = getattr(a, f.name), getattr(b, f.name)
            if isinstance(va, np.ndarray):
                np.testing.assert_array_equal(va, vb, err_msg=f"{f.name} at step {k}")
            else:
                assert va == vb or (va != va and vb != vb), (f.name, k, va, vb)
        outs.append(a)
    for name in ("rejected_inputs", "faults", "law_faults", "lost_samples"):
        assert getattr(direct, name) == getattr(checked, name), name
    assert direct.rejected_inputs == 2 and direct.lost_samples == 1
    assert outs[12].fault and outs[20].setpoint_stale and outs[25].setpoint_stale
    assert not outs[39].fault


def test_outputs_are_the_callers(model, traj):
    """Each ControlOutput's arrays are its own: the next update does not change them."""
    cfg = load_controller_config()
    ctl = Controller(model, cfg, "rac_afc")
    th0 = model.inverse_kinematics(traj.setpoint(0.0).pose)
    z = np.zeros(3)
    first = ctl.update(0.0, ActuatorSample(th0, z, z, z), traj.setpoint(0.0))
    kept = {name: getattr(first, name).copy() for name in ARRAYS}
    ctl.update(cfg.control_period, ActuatorSample(th0 + 1e-3, z + 0.1, z + 1.0, z + 2.0),
               traj.setpoint(cfg.control_period))
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(first, name), kept[name], err_msg=name)
