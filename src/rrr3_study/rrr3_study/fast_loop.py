"""The compiled ROS-free closed loop: ``run_closed_loop(..., engine="fast")``, the default engine.

The same lockstep loop as ``closed_loop.run_closed_loop`` (the reference), with every per-step
computation in one numba-compiled driver (``_loop``) that calls the kernels the reference classes
run, so that no law exists twice:

    plant        rrr3_sim.plant.plant_step_ws (the kernel of Plant.step: RK4 and the stop check's
                 sufficient test), closed_form joint_angle_terms, margin_terms (the stop check
                 when the sufficient test cannot decide)
    sensors      rrr3_sim.sensor_models.measure_kernel (SensorModel.measure)
    controller   inertia_estimation.estimator_kernel (the online IN, contraction or diagonal,
                 or the climb and schedule references; InertiaEstimator.update),
                 then rrr3_control.controllers.control_step: the step Controller.update runs
                 (pose estimate, the mode's law, AFC, clipped command) on the Controller's own
                 parameters and state (Controller.step_params, step_state)
    divergence   divergence.monitor_kernel, divergence.tracking_error_kernel (DivergenceMonitor)

The open-loop inputs are computed before the loop by the reference objects themselves: the
setpoints (ButterflyTrajectory.motion, the setpoint formula on arrays), the disturbance at every
RK4 stage time (the scenario's Disturbance.sample) and the sensor noise (the SensorModel's seeded
generator, drawn in the order measure draws it).

At a control rate below the plant rate (a sampled-data run, rrr3_sim.control_rate) the driver
steps the plant, its sensors and the monitor at every plant step and the controller at every
``every``-th one only (the Controller built at the control period), holding its output between,
as the reference does.

Equal to the reference to rounding (tests/test_fast_loop.py: 1e-12 in every mode, with and without
the harmonic disturbance, with sensor models, at a quarter of the plant rate): compiled numpy matrix
products and sin/cos may differ from the interpreted ones in the last bit. Whatever the driver does
not cover makes ``run_fast`` return the reason (a string) instead of a ``FastRun``, and the caller
runs the reference loop, which then gives the reference's result or raises the reference's
exception: a controller fault (rejected sample, failed pose estimate, non-finite torque), a plant
failure or singularity stop, an online IN estimator other than 'contraction', 'diagonal' and the
references 'climb' and 'schedule' (the rls and gradient estimators), a plug-in law (a registry mode
the compiled step does not serve; ``fast_unsupported`` names these two before a run).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from rrr3_control.controllers import STEP_OK, ControllerConfig, control_step
from rrr3_control.inertia_estimation import COMPILED_ESTIMATORS, estimator_kernel
from rrr3_control.registry import check_mode
from rrr3_model import closed_form as cf
from rrr3_model.jit import njit
from rrr3_sim.disturbance import NoDisturbance, disturbance_from_config
from rrr3_sim.integrators import rk4_work
from rrr3_sim.plant import margins_below, plant_step_ws
from rrr3_sim.sensor_models import ACCELERATION_CODES, measure_kernel

from .divergence import OK as MONITOR_OK
from .divergence import monitor_kernel, tracking_error_kernel

__all__ = ["ENGINES", "DEFAULT_ENGINE", "LoopParts", "FastRun", "run_fast", "fast_supported",
           "fast_unsupported"]

#: the closed loop's engines: the reference (interpreted classes) and the compiled driver
ENGINES = ("reference", "fast")
#: the engine of run_closed_loop, its CLI and the sweeps unless one is asked for
DEFAULT_ENGINE = "fast"

# _loop's exit codes
_DONE, _FAULT, _PLANT = 0, 1, 2

# recorded (n, 3) arrays, in the order of _loop's rec tuple
_REC3 = (
    "desired_pose", "actual_pose", "estimated_pose", "desired_velocity", "actual_velocity",
    "pose_error", "velocity_error", "torque", "applied_torque", "disturbance",
    "disturbance_estimate", "inertia_estimate",
)


@njit
def _finite3_k(a: np.ndarray) -> bool:
    """All three entries of a (3,) finite."""
    return math.isfinite(a[0]) and math.isfinite(a[1]) and math.isfinite(a[2])


@njit
def _loop(n: int, every: int, plant: tuple[Any, ...], sensors: tuple[Any, ...],
          inputs: tuple[Any, ...], controller: tuple[Any, ...], estimator: tuple[Any, ...],
          monitor: tuple[Any, ...], rec: tuple[Any, ...]) -> tuple[int, int, int]:
    """The lockstep loop over n plant steps; returns (steps recorded, exit code, monitor code).

    every: plant steps per control period (rrr3_sim.control_rate.ControlRate.every): the
    controller is asked at the plant steps k with k % every == 0 (ControlRate.is_sample) and its
    output held over the steps between; the plant, its sensors, the stray burst and the monitor
    step at every plant step.

    plant: (s0 (6,), theta''_0 (3,), disturbance at t_0 (3,), stage disturbances (n, nsub, 3, 3),
    h, nsub, packed parameters, torque limit (3,), stop margin); sensors: (exact, encoder quantum,
    velocity by difference, acceleration code, dt, accelerometer bias (3,), its noise (n, 3),
    torque noisy, torque noise (n, 3)); inputs: (setpoint pose, velocity, acceleration (n, 3),
    stray-burst mask (n,), its torque (3,)); controller: (control_step's mode, StepParams,
    StepState, StepOutput, scratch, singularity threshold); estimator: the compiled IN estimator's
    arrays (estimator_kernel); monitor: (window, state, max position and orientation errors,
    samples needed, stop on divergence); rec: the recorded arrays (_REC3, then saturated, near
    singularity, margin)."""
    s0, thdd0, dist0, dist_stage, h, nsub, p_plant, limit_plant, stop_margin = plant
    sens_exact, quantum, vel_diff, acc_code, dt, bias, acc_noise, torque_noisy, eff_noise = sensors
    ref_pose, ref_vel, ref_acc, stray_mask, stray_tau = inputs
    mode, prm, st, out, work, sing_thr = controller
    ie_prev_q, ie_hist, ie_prev_y, ie_st, ie_js, ie_prm = estimator
    mon_window, mon_st, max_pos, max_phi, need, stop_on_divergence = monitor
    r_des, r_act, r_est, r_desv, r_actv, r_e, r_de, r_tau, r_app, r_dist, r_dest, r_in, \
        r_sat, r_near, r_margin = rec
    afc, adaptive = mode[1], mode[2]
    s = s0.copy()
    s_out = np.empty(6)
    sdot = np.empty(6)
    thdd = thdd0.copy()
    q9 = np.empty(9)
    margins_p = np.empty(cf.N_MARGINS)
    tau_applied = np.zeros(3)
    sat_p = np.empty(3, dtype=np.bool_)
    dist_k = dist0.copy()
    prev_pos = np.zeros(3)
    prev_vel = np.zeros(3)
    rk4_w = rk4_work()                      # the plant's scratch, allocated once
    # the step's own copies, written element by element each step (no allocation per step):
    # the exact sensors and the online IN
    th_b = np.empty(3)
    thd_b = np.empty(3)
    thdd_b = np.empty(3)
    q_b = np.empty(3)
    inertia = np.empty(3)
    for k in range(n):
        # the plant's sensors at t_k (Plant.sensors)
        if cf.joint_angle_terms(s, p_plant, q9, thd_b) != cf.OK:
            return k, _PLANT, MONITOR_OK
        for j in range(3):
            th_b[j] = q9[j]
            thdd_b[j] = thdd[j]
            q_b[j] = tau_applied[j]
        theta = th_b
        theta_d = thd_b
        theta_dd = thdd_b
        q_meas = q_b
        if not sens_exact:
            theta, theta_d, theta_dd, q_meas = measure_kernel(
                k == 0, theta, theta_d, theta_dd, q_meas, prev_pos, prev_vel, quantum, vel_diff,
                acc_code, dt, bias, acc_noise[k], torque_noisy, eff_noise[k],
            )
            prev_pos = theta.copy()     # the measured values may be th_b / thd_b themselves,
            prev_vel = theta_d.copy()   # which the next step writes before it reads these
        # the controller (Controller.update) at a sample: the accepted inputs, the online IN,
        # control_step; between samples its last output is held (zero-order hold)
        if k % every == 0:
            if not (_finite3_k(theta) and _finite3_k(theta_d) and _finite3_k(theta_dd)
                    and _finite3_k(q_meas)):
                return k, _FAULT, MONITOR_OK
            estimator_kernel(q_meas, theta_dd, ie_prev_q, ie_hist, ie_prev_y, ie_st, ie_js,
                             ie_prm, inertia)
            if control_step((theta, theta_d, theta_dd, q_meas),
                            (ref_pose[k], ref_vel[k], ref_acc[k]), inertia, mode, prm, st, out,
                            work) != STEP_OK:
                return k, _FAULT, MONITOR_OK
        margin = min(out.margins[0], out.margins[1])
        # the actuators: the stray burst's torque instead of the command during its steps
        cmd = stray_tau if stray_mask[k] else out.torque
        status, above = plant_step_ws(
            s, cmd, limit_plant, dist_stage[k], h, nsub, p_plant, s_out, sdot, thdd,
            tau_applied, sat_p, stop_margin, rk4_w,
        )
        if status != cf.OK:
            return k, _PLANT, MONITOR_OK
        # Plant.step's stop check (the plant's margins are not recorded): the exact margins
        # only when the sufficient test cannot decide
        if not above and margins_below(s_out, p_plant, stop_margin, margins_p):
            return k, _PLANT, MONITOR_OK
        r_des[k] = ref_pose[k]
        r_desv[k] = ref_vel[k]
        r_act[k] = s[:3]
        r_actv[k] = s[3:]
        r_est[k] = out.pose
        r_e[k] = out.e
        r_de[k] = out.de
        r_tau[k] = out.torque
        r_app[k] = tau_applied
        r_dist[k] = dist_k
        for j in range(3):
            r_dest[k, j] = -st.tau_d[1 if adaptive else 0, j] if afc else 0.0
        r_in[k] = inertia
        r_sat[k] = out.codes[1] != 0 or sat_p[0] or sat_p[1] or sat_p[2]
        r_near[k] = not (margin >= sing_thr)
        r_margin[k] = margin
        s, s_out = s_out, s
        for j in range(3):
            dist_k[j] = dist_stage[k][nsub - 1, 2, j]
        # the divergence monitor on the ground truth at t_k (closed_loop.divergence_step)
        pos_err, phi_err = tracking_error_kernel(r_des[k], r_act[k])
        code = monitor_kernel(pos_err, phi_err, r_sat[k], mon_window, mon_st, max_pos, max_phi,
                              need)
        if code != MONITOR_OK and stop_on_divergence:
            return k + 1, _DONE, code
    return n, _DONE, MONITOR_OK


def fast_unsupported(mode: str, cfg: ControllerConfig) -> str:
    """Why the compiled driver does not cover this configuration, '' when it does. It covers
    every built-in mode, outer loop and AFC form (they are control_step's) and the 'contraction'
    and 'diagonal' online IN estimators and the 'climb' and 'schedule' references
    (estimator_kernel, which runs in every mode; the back-off,
    aafc_backoff < 1, is part of contraction_kernel, so it is covered too); a plug-in law (a
    registry mode without a compiled step) is not covered."""
    if check_mode(mode).compiled is None:
        return f"mode {mode!r} is a plug-in law (compiled: the built-in modes only)"
    if cfg.aafc_estimator not in COMPILED_ESTIMATORS:
        return (f"aafc_estimator {cfg.aafc_estimator!r} "
                f"(compiled: {', '.join(COMPILED_ESTIMATORS)})")
    return ""


def fast_supported(mode: str, cfg: ControllerConfig) -> bool:
    """True when the compiled driver covers this configuration (``fast_unsupported`` is '')."""
    return not fast_unsupported(mode, cfg)


class LoopParts(NamedTuple):
    """The objects of one closed-loop run, built by the reference (closed_loop._loop_parts): the
    Scenario, rrr3_sim Plant (reset to the start), the controller's Rrr3Model, the
    ButterflyTrajectory, the Controller (reset), the DivergenceCriterion and a fresh
    DivergenceMonitor, the number of steps."""

    scenario: Any
    plant: Any
    ctl_model: Any
    traj: Any
    ctl: Any
    criterion: Any
    monitor: Any
    n: int


class FastRun(NamedTuple):
    """A run of the compiled loop: the recorded arrays (the Trace's fields but t, ``steps`` long),
    the steps recorded and the run's DivergenceCriterion."""

    arrays: dict[str, np.ndarray]
    steps: int
    criterion: Any


def run_fast(parts: LoopParts, stray: Any, stop_on_divergence: bool,
             every: int = 1) -> FastRun | str:
    """Run the compiled loop on fresh ``parts`` (their states are used up); returns the FastRun,
    or why the driver does not cover the run (module docstring; the caller runs the reference
    then, on fresh objects). every: plant steps per control period (ControlRate.every; the
    controller of ``parts`` built at that period, closed_loop._loop_parts)."""
    scenario, plant, ctl_model, traj, ctl, criterion, monitor, n = parts
    cfg = ctl.config
    reason = fast_unsupported(scenario.mode, cfg)
    if reason:
        return reason
    dt = plant.config.dt  # the plant step: n, the setpoints and the trace are per plant step

    # open-loop inputs, from the reference objects
    steps = np.arange(n)
    ref = traj.motion(steps * dt)
    nsub = plant.config.substeps
    t_k = plant._t0 + steps * dt  # = Plant.t at step k
    if type(plant.disturbance) is NoDisturbance:
        dist_stage = np.zeros((n, nsub, 3, 3))
    else:
        fresh = disturbance_from_config(dict(scenario.disturbance))  # its own (noise) state
        times = (t_k[:, None] + plant._stage_offsets.ravel()[None, :]).ravel()
        dist_stage = fresh.sample(times).reshape(n, nsub, 3, 3)
    sm = plant.sensor_model
    sc = sm.config
    acc_code = ACCELERATION_CODES[sc.acceleration]
    noisy = sc.torque == "noisy"
    draws = np.random.default_rng(sc.seed).standard_normal(
        (n, 3 * (int(acc_code == 2) + int(noisy)))
    )
    acc_noise = sm._acc_std * draws[:, :3] if acc_code == 2 else np.zeros((n, 3))
    eff_noise = sc.torque_noise_std * draws[:, -3:] if noisy else np.zeros((n, 3))
    stray_mask = np.zeros(n, dtype=np.bool_)
    stray_tau = np.zeros(3)
    if stray is not None:
        stray_mask[stray.start_step:stray.start_step + stray.steps] = True
        stray_tau = np.array(stray.torque, dtype=float)

    ie = ctl.inertia_estimator
    rec = {k: np.zeros((n, 3)) for k in _REC3}
    saturated = np.zeros(n, dtype=np.bool_)
    near = np.zeros(n, dtype=np.bool_)
    margin = np.zeros(n)
    done, code, _ = _loop(
        n,
        int(every),
        (plant._s, plant._thdd, np.asarray(plant._dist, dtype=float), dist_stage, plant._h, nsub,
         plant._p, plant._limit, plant.config.singularity_stop_margin),
        (sc.exact, sm._quantum, sc.velocity == "difference", acc_code, sm.dt, sm._bias,
         acc_noise, noisy, eff_noise),
        (np.ascontiguousarray(ref.pose), np.ascontiguousarray(ref.velocity),
         np.ascontiguousarray(ref.acceleration), stray_mask, stray_tau),
        (ctl.step_mode, ctl.step_params, ctl.step_state, ctl.step_output, ctl.step_scratch,
         cfg.singularity_threshold),
        (ie._c_prev_q, ie._c_hist, ie._c_prev_y, ie._cst, ie._js, ie._cprm),
        (monitor._window, monitor._st, criterion.max_position_error_m,
         criterion.max_orientation_error_rad, monitor._need, stop_on_divergence),
        (*(rec[k] for k in _REC3), saturated, near, margin),
    )
    if code == _FAULT:
        return f"a controller fault at step {done} (rejected sample, pose estimate or torque)"
    if code == _PLANT:
        return f"the plant failed or stopped at step {done}"
    out: dict[str, np.ndarray] = {k: v[:done] for k, v in rec.items()}
    out["saturated"], out["near_singularity"], out["singularity_margin"] = (
        saturated[:done], near[:done], margin[:done]
    )
    return FastRun(out, done, criterion)
