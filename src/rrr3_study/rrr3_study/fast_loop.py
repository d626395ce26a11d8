"""The compiled ROS-free closed loop: ``run_closed_loop(..., engine="fast")``, the default engine.

The same lockstep loop as ``closed_loop.run_closed_loop`` (the reference), with every per-step
computation in one numba-compiled driver (``_loop``) that calls the kernels the reference classes
run interpreted, so that no law exists twice:

    plant        rrr3_sim.plant.plant_step_ws (the kernel of Plant.step: RK4 and the stop check's
                 sufficient test), closed_form joint_angle_terms, margin_terms (the stop check
                 when the sufficient test cannot decide)
    sensors      rrr3_sim.sensor_models.measure_kernel (SensorModel.measure)
    pose         closed_form.direct_kinematics_newton, closed_form.control_terms (Rrr3Model)
    laws         rrr3_control.rac *_kernel, fuzzy._product_sum_pd (RuleCoupledFuzzyPD),
                 afc.afc_*_kernel (ActiveForceControl), inertia_estimation.contraction_kernel
    divergence   divergence.monitor_kernel, divergence.tracking_error_kernel (DivergenceMonitor)

The open-loop inputs are computed before the loop by the reference objects themselves: the
setpoints (ButterflyTrajectory.motion, the setpoint formula on arrays), the disturbance at every
RK4 stage time (the scenario's Disturbance.sample) and the sensor noise (the SensorModel's seeded
generator, drawn in the order measure draws it). The configuration (gains, fuzzy scales, AFC
filter, limits) is read from the reference Controller and Plant objects built for the run.

Equal to the reference to rounding (tests/test_fast_loop.py: 1e-12 in every mode, with and
without the harmonic disturbance, with sensor models): compiled numpy matrix products and sin/cos
may differ from the interpreted ones in the last bit. Whatever the driver does not cover makes
``run_fast`` return the reason (a string) instead of a ``FastRun``, and the caller runs the
reference loop, which then gives the reference's result or raises the reference's exception: a
controller fault (rejected sample, failed pose estimate, non-finite torque), a plant failure or
singularity stop, a fuzzy PD with min_max inference, an online IN estimator other than
'contraction' (``fast_unsupported`` names the last two before a run).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from rrr3_control.afc import (
    afc_base_kernel,
    afc_command_kernel,
    afc_nominal_kernel,
    afc_update_kernel,
    clip_scalar,
)
from rrr3_control.controllers import ControllerConfig, check_mode
from rrr3_control.fuzzy import _product_sum_pd
from rrr3_control.inertia_estimation import contraction_kernel
from rrr3_control.rac import (
    computed_torque_kernel,
    joint_reference_acceleration_kernel,
    linear_pd_kernel,
    resolved_acceleration_kernel,
    tracking_errors_kernel,
)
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

# recorded (n, 3) arrays, in _loop's argument order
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
def _loop(
    n: int, s0: np.ndarray, thdd0: np.ndarray, dist0: np.ndarray, dist_stage: np.ndarray, h: float,
    nsub: int,
    p_plant: np.ndarray, limit_plant: np.ndarray, stop_margin: float,
    sens_exact: bool, quantum: float, vel_diff: bool, acc_code: int, dt: float, bias: np.ndarray,
    acc_noise: np.ndarray, torque_noisy: bool, eff_noise: np.ndarray,
    ref_pose: np.ndarray, ref_vel: np.ndarray, ref_acc: np.ndarray,
    p_ctl: np.ndarray, dk_tol: float, dk_iter: int, dk_step: float, dk_jump: float, dk_mode: bool,
    fuzzy: bool, kp: np.ndarray, kd: np.ndarray, s_e: np.ndarray, s_de: np.ndarray, s_u: np.ndarray,
    peaks_e: np.ndarray, peaks_de: np.ndarray,
    afc: bool, adaptive: bool, classic: bool, afc_inertia: np.ndarray, lim_ctl: np.ndarray,
    band: float, alpha: float, sing_thr: float,
    ie_prev_q: np.ndarray, ie_hist: np.ndarray, ie_prev_y: np.ndarray, ie_st: np.ndarray,
    ie_prm: np.ndarray,
    mon_window: np.ndarray, mon_st: np.ndarray, max_pos: float, max_phi: float, need: float,
    stop_on_divergence: bool,
    stray_mask: np.ndarray, stray_tau: np.ndarray,
    r_des: np.ndarray, r_act: np.ndarray, r_est: np.ndarray, r_desv: np.ndarray, r_actv: np.ndarray,
    r_e: np.ndarray, r_de: np.ndarray, r_tau: np.ndarray, r_app: np.ndarray, r_dist: np.ndarray,
    r_dest: np.ndarray, r_in: np.ndarray, r_sat: np.ndarray, r_near: np.ndarray,
    r_margin: np.ndarray,
) -> tuple[int, int, int]:
    """The lockstep loop over n steps; returns (steps recorded, exit code, monitor code)."""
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
    pose_est = np.zeros(3)
    dk_x = np.empty(3)
    dk_info = np.empty(cf.DK_INFO_SIZE)
    vel = np.empty(3)
    jac = np.empty((3, 3))
    jac_dot = np.empty((3, 3))
    jdxd = np.empty(3)
    mass = np.empty((3, 3))
    c_th = np.empty(3)
    grav = np.empty(3)
    margins_c = np.empty(cf.N_MARGINS)
    y1 = np.zeros(3)
    y2 = np.zeros(3)
    y1_valid = False
    y2_valid = False
    est1 = np.zeros(3)
    est2 = np.zeros(3)
    tau_sat = np.zeros(3)                   # the clipped command; the AFC's last own torque
    last_torque = tau_sat
    zero3 = np.zeros(3)
    e = np.empty(3)                         # the law's intermediate results, written each step
    de = np.empty(3)
    u_pd = np.empty(3)
    acc_ref = np.empty(3)
    th_ref_dd = np.empty(3)
    work3 = np.empty(3)
    bias_t = np.empty(3)
    nom = np.empty(3)
    tau_ct = np.empty(3)
    base = np.empty(3)
    tau_afc = np.empty(3)
    rk4_w = rk4_work()                      # the kernels' scratch, allocated once
    dk_w = cf.direct_kinematics_work()
    ct_w = cf.control_terms_work()
    # the step's own copies, written element by element each step (no allocation per step):
    # the exact sensors, the online IN, the pose seed and estimate, the end disturbance
    th_b = np.empty(3)
    thd_b = np.empty(3)
    thdd_b = np.empty(3)
    q_b = np.empty(3)
    inertia = np.empty(3)
    seed = np.empty(3)
    pose = np.empty(3)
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
        # the controller (Controller.update): inputs, online IN, pose estimate, law
        if not (_finite3_k(theta) and _finite3_k(theta_d) and _finite3_k(theta_dd)
                and _finite3_k(q_meas)):
            return k, _FAULT, MONITOR_OK
        contraction_kernel(q_meas, theta_dd, ie_prev_q, ie_hist, ie_prev_y, ie_st, ie_prm)
        for j in range(3):
            inertia[j] = ie_st[8]
            seed[j] = pose_est[j] if k > 0 else ref_pose[k][j]
        if cf.direct_kinematics_newton_ws(
            theta, seed, p_ctl, dk_tol, dk_iter, dk_step, dk_jump, dk_mode, dk_x, dk_info, dk_w
        ) != cf.OK or not _finite3_k(dk_x):
            return k, _FAULT, MONITOR_OK
        for j in range(3):
            pose[j] = dk_x[j]
        if cf.control_terms_ws(
            pose, theta_d, True, p_ctl, vel, jac, jac_dot, jdxd, mass, c_th, grav, margins_c, ct_w
        ) != cf.OK or not _finite3_k(vel):
            return k, _FAULT, MONITOR_OK
        margin = min(margins_c[0], margins_c[1])
        pose_est = pose
        vel_k = vel                 # control_terms' output, not written again in this step
        tracking_errors_kernel(ref_pose[k], ref_vel[k], pose, vel_k, e, de)
        if fuzzy:
            _product_sum_pd(e, de, s_e, s_de, s_u, peaks_e, peaks_de, True, u_pd)
        else:
            linear_pd_kernel(e, de, kp, kd, u_pd)
        resolved_acceleration_kernel(ref_acc[k], u_pd, acc_ref)
        joint_reference_acceleration_kernel(jac, jac_dot, acc_ref, vel_k, th_ref_dd, work3)
        for j in range(3):
            bias_t[j] = c_th[j] + grav[j]
        afc_nominal_kernel(classic, afc_inertia, theta_dd, mass, bias_t, nom)
        y1_valid, _b1 = afc_update_kernel(
            q_meas, nom, last_torque, True, lim_ctl, band, alpha, y1, y1_valid, est1
        )
        afc_nominal_kernel(classic, inertia, theta_dd, mass, bias_t, nom)
        y2_valid, _b2 = afc_update_kernel(
            q_meas, nom, last_torque, True, lim_ctl, band, alpha, y2, y2_valid, est2
        )
        computed_torque_kernel(mass, bias_t, th_ref_dd, tau_ct)
        if not afc:
            tau = tau_ct
        elif adaptive:
            afc_base_kernel(classic, inertia, th_ref_dd, tau_ct, base)
            afc_command_kernel(base, est2, lim_ctl, tau_afc)
            tau = tau_afc
        else:
            afc_base_kernel(classic, afc_inertia, th_ref_dd, tau_ct, base)
            afc_command_kernel(base, est1, lim_ctl, tau_afc)
            tau = tau_afc
        if not _finite3_k(tau):
            return k, _FAULT, MONITOR_OK
        sat_c = False
        for j in range(3):          # np.clip(tau, -lim, lim); last_torque is this buffer
            tau_sat[j] = clip_scalar(tau[j], lim_ctl[j])
            sat_c = sat_c or tau_sat[j] != tau[j]
        # the actuators: the stray burst's torque instead of the command during its steps
        cmd = stray_tau if stray_mask[k] else tau_sat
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
        r_est[k] = pose
        r_e[k] = e
        r_de[k] = de
        r_tau[k] = tau_sat
        r_app[k] = tau_applied
        r_dist[k] = dist_k
        if afc:
            est = est2 if adaptive else est1
            for j in range(3):
                r_dest[k, j] = -est[j]
        else:
            r_dest[k] = zero3
        r_in[k] = inertia
        r_sat[k] = sat_c or sat_p[0] or sat_p[1] or sat_p[2]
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
    product-sum fuzzy inference and the 'contraction' online IN estimator (which runs in every
    mode; its back-off, aafc_backoff < 1, is part of contraction_kernel, so it is covered too)."""
    check_mode(mode)
    if cfg.fuzzy_inference != "product_sum":
        return f"fuzzy_inference {cfg.fuzzy_inference!r} (compiled: 'product_sum' only)"
    if cfg.aafc_estimator != "contraction":
        return f"aafc_estimator {cfg.aafc_estimator!r} (compiled: 'contraction' only)"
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


def run_fast(parts: LoopParts, stray: Any, stop_on_divergence: bool) -> FastRun | str:
    """Run the compiled loop on fresh ``parts`` (their states are used up); returns the FastRun,
    or why the driver does not cover the run (module docstring; the caller runs the reference
    then, on fresh objects)."""
    scenario, plant, ctl_model, traj, ctl, criterion, monitor, n = parts
    cfg = ctl.config
    reason = fast_unsupported(scenario.mode, cfg)
    if reason:
        return reason
    dt = cfg.control_period
    spec = check_mode(scenario.mode)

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

    fz = ctl.fuzzy
    ie = ctl.inertia_estimator
    rec = {k: np.zeros((n, 3)) for k in _REC3}
    saturated = np.zeros(n, dtype=np.bool_)
    near = np.zeros(n, dtype=np.bool_)
    margin = np.zeros(n)
    done, code, _ = _loop(
        n, plant._s, plant._thdd, np.asarray(plant._dist, dtype=float), dist_stage, plant._h,
        nsub, plant._p, plant._limit, plant.config.singularity_stop_margin,
        sc.exact, sm._quantum, sc.velocity == "difference", acc_code, sm.dt, sm._bias,
        acc_noise, noisy, eff_noise,
        np.ascontiguousarray(ref.pose), np.ascontiguousarray(ref.velocity),
        np.ascontiguousarray(ref.acceleration),
        ctl_model.packed, *ctl_model.direct_kinematics_settings(),
        spec.outer == "fuzzy", np.asarray(cfg.kp), np.asarray(cfg.kd), fz.s_e, fz.s_de, fz.s_u,
        fz._peaks_e, fz._peaks_de,
        spec.afc, spec.adaptive, cfg.afc_combination == "classic", ctl.afc.inertia,
        ctl.afc._limit, ctl.afc._band, ctl.afc._filter.alpha, cfg.singularity_threshold,
        ie._c_prev_q, ie._c_hist, ie._c_prev_y, ie._cst, ie._cprm,
        monitor._window, monitor._st, criterion.max_position_error_m,
        criterion.max_orientation_error_rad, monitor._need, stop_on_divergence,
        stray_mask, stray_tau,
        *(rec[k] for k in _REC3), saturated, near, margin,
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
