"""The ROS-free closed loop: plant + butterfly trajectory + controller, lockstep at the control
rate.

Lockstep semantics (the same as the ROS graph's): at step k the controller sees the plant's sensors
at t_k = k dt and the setpoint of t_k; its torque is held over [t_k, t_k+1]. At a control rate
below the plant rate (``control_rate_hz``, rrr3_sim.control_rate: a sampled-data run) it is asked
only at every plant rate / control rate-th step and its output held over the plant steps
between, in both engines. Returns a ``Trace``
(arrays over k = 0..N-1) and its tracking metrics (rrr3_study.metrics). What is run is a
``rrr3_study.scenario`` Scenario (mode, disturbance, duration, start, overrides; defaults from the
packaged YAML).

Two engines run the loop: 'fast' (the default: rrr3_study.fast_loop, compiled) and 'reference'
(the controller, plant and monitor classes step by step). Where the fast engine does not cover a
run (a plug-in law among others: it serves the built-in modes), the reference runs it; the
metrics say which engine ran (``engine``) and why the fast one did not (``engine_fallback``, ''
when the engine asked for ran). A run of a plug-in law also reports its faults (``law_faults``:
steps whose law raised or gave no usable torque, the torque held safe; ``law_fault``: the first
one's message, '' if none).

    # every mode x {none, harmonic}, the path's duration
    python -m rrr3_study.closed_loop table [--engine reference]
    python -m rrr3_study.closed_loop derive-ranges    # fuzzy normalisation ranges from RAC
    python -m rrr3_study.closed_loop run SCENARIO     # one packaged name or YAML file
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from rrr3_control.controllers import (
    ActuatorSample,
    ControllerConfig,
    load_controller_config,
    make_controller,
)
from rrr3_control.fuzzy import derive_error_ranges
from rrr3_control.inertia_estimation import convergence_time
from rrr3_sim.control_rate import ControlRate
from rrr3_sim.disturbance import named_disturbance
from rrr3_sim.errors import ControlRateError

from .divergence import (
    DivergenceCriterion,
    DivergenceMonitor,
    step_errors,
)
from .errors import ScenarioError
from .fast_loop import DEFAULT_ENGINE, ENGINES, FastRun, LoopParts, fast_unsupported, run_fast
from .metrics import format_metrics_table, tracking_metrics

# Scenario and load_scenario are imported here for existing callers; the concept is scenario.py's.
from .scenario import (  # noqa: F401
    ResolvedScenario,
    Scenario,
    ScenarioSource,
    load_scenario,
    make_scenario,
    resolve,
    resolve_scenario,
    scenario_plant_config,
    sensor_config,
    start_state,
)
from .stray_burst import StrayBurst

if TYPE_CHECKING:
    from rrr3_model.params import RobotParams
    from rrr3_sim.plant import Plant, PlantConfig
    from rrr3_sim.sensor_models import SensorConfig

__all__ = [
    "HARMONIC",
    "PAPER_DISTURBANCES",
    "ENGINES",
    "DEFAULT_ENGINE",
    "Trace",
    "run_closed_loop",
    "divergence_step",
    "compute_metrics",
    "paper_table",
    "derive_ranges_from_rac",
]

#: The disturbances of the paper's runs, by name (rrr3_sim config/disturbances.yaml).
PAPER_DISTURBANCES = ("none", "harmonic")
#: The paper's disturbance (20 sin(50 t) N m on joint 1), read from rrr3_sim's
#: config/disturbances.yaml (read-only view; the YAML is the one source).
HARMONIC: Mapping[str, Any] = MappingProxyType(named_disturbance("harmonic"))


@dataclass
class Trace:
    """Arrays over the control steps k = 0..N-1 (t_k = k dt).

    t (N,) [s]; desired_pose, actual_pose (ground truth), estimated_pose (N, 3) [m, m, rad];
    desired_velocity, actual_velocity (N, 3); pose_error, velocity_error (N, 3) as seen by the
    controller; torque (N, 3) [N m] commanded (held over [t_k, t_k+1]); applied_torque (N, 3) after
    the plant's limit; disturbance (N, 3) [N m] applied at t_k (ground truth); disturbance_estimate
    (N, 3) [N m] (zeros without AFC); saturated (N,) bool (controller or plant clipped);
    near_singularity (N,) bool; singularity_margin (N,); inertia_estimate (N, 3) [kg m^2]: the
    controller's online IN (None when not recorded); engine: the loop that ran it
    ('reference' or 'fast', run_closed_loop; a trace of the ROS graph says 'reference').
    """

    t: np.ndarray
    desired_pose: np.ndarray
    actual_pose: np.ndarray
    estimated_pose: np.ndarray
    desired_velocity: np.ndarray
    actual_velocity: np.ndarray
    pose_error: np.ndarray
    velocity_error: np.ndarray
    torque: np.ndarray
    applied_torque: np.ndarray
    disturbance: np.ndarray
    disturbance_estimate: np.ndarray
    saturated: np.ndarray
    near_singularity: np.ndarray
    singularity_margin: np.ndarray
    mode: str = ""
    inertia_estimate: np.ndarray | None = None
    engine: str = "reference"


def _make_plant(scenario: Scenario, dt: float, robot: RobotParams) -> Plant:
    """rrr3_sim's Plant for the scenario outside a run (a run's is made from its ResolvedScenario,
    ``_loop_parts``): the plant's robot ``robot``, step ``dt`` [s], started at the scenario's
    start state, its plant_overrides, disturbance and sensor models."""
    pose, vel = start_state(scenario, robot)
    return _new_plant(
        scenario_plant_config(scenario, dt, pose, vel), robot, sensor_config(scenario), dt
    )


def _new_plant(config: PlantConfig, robot: RobotParams, sensors: SensorConfig,
               dt: float) -> Plant:
    """A fresh rrr3_sim Plant of a PlantConfig, a RobotParams and a SensorConfig (step dt)."""
    from rrr3_sim.plant import Plant
    from rrr3_sim.sensor_models import SensorModel

    return Plant(config, robot, sensor_model=SensorModel(sensors, dt))


def _loop_parts(rs: ResolvedScenario, rate: ControlRate | None = None) -> LoopParts:
    """The objects of one run, fresh, from the resolved scenario's parts: (scenario, plant (the
    plant's robot and configuration, the sensor models; step rs.dt), controller model,
    trajectory, controller (reset; its control_period the period of ``rate``, the rate it is
    asked at; None: the plant rate), divergence criterion, monitor, plant steps n)."""
    from rrr3_model.model import Rrr3Model

    if rate is None:
        rate = ControlRate(rs.dt)

    plant = _new_plant(rs.plant_config, rs.plant_robot, rs.sensor_config, rs.dt)
    ctl_model = Rrr3Model(rs.controller_robot)
    cfg = rs.controller_config  # its own object at the plant rate, else one at the rate's period
    if cfg.control_period != rate.period:
        cfg = replace(cfg, control_period=rate.period)
    ctl = make_controller(rs.mode, ctl_model, cfg, rs.law_params)
    ctl.reset()
    monitor = DivergenceMonitor(rs.divergence)
    return LoopParts(
        rs.scenario, plant, ctl_model, rs.trajectory, ctl, rs.divergence, monitor, rs.steps
    )


def run_closed_loop(
    scenario: ScenarioSource,
    controller_config: ControllerConfig | None = None,
    stray: StrayBurst | None = None,
    stop_on_divergence: bool = True,
    engine: str = DEFAULT_ENGINE,
    control_rate_hz: float = 0.0,
) -> tuple[Trace, dict[str, Any]]:
    """Run one scenario; returns (Trace, metrics). See the module docstring for the semantics.

    scenario: a ResolvedScenario, or what ``scenario.resolve`` takes (a Scenario, keys, a name or
    a path), resolved once here; controller_config: instead of the scenario's (resolve).

    engine: 'fast' (the default; rrr3_study.fast_loop: the reference's kernels compiled into
    one loop, equal to the reference to rounding; make bench: closed_loop_rtf_by_mode against
    closed_loop_rtf_by_mode_reference) or 'reference' (the controller, plant and monitor
    classes, step by step in Python). A run the fast engine does not cover is run by the
    reference; the metrics' ``engine`` names the engine that ran and ``engine_fallback`` why the
    fast one did not ('' when the engine asked for ran). docs/control.md, section Engines and
    the golden results.

    stray: a StrayBurst whose torques the actuators apply instead of the controller's command
    during its steps (a second publisher on the command topic).
    stop_on_divergence: stop at the first step the divergence monitor (rrr3_study.divergence,
    the scenario's divergence_overrides) flags; the trace then ends with that step and the
    metrics carry diverged = True and the reason.
    control_rate_hz: a sampled-data run (rrr3_sim.control_rate.ControlRate, as the simulator
    node's parameter of that name; 0 = the plant rate): the plant steps at the scenario's dt,
    the controller (its control_period = 1 / control_rate_hz) is asked only at every
    plant rate / control_rate_hz-th step and its output held over the steps between; the
    trace stays per plant step (its controller columns held between samples). Both engines run
    it. ScenarioError when the rate does not divide the plant rate.
    """
    if engine not in ENGINES:
        raise ScenarioError(f"closed loop: engine {engine!r} is not one of {ENGINES}")
    rs = resolve(scenario, controller_config)
    dt = rs.dt
    try:
        rate = ControlRate(dt, control_rate_hz)
    except ControlRateError as exc:
        raise ScenarioError(f"closed loop: {exc}") from exc
    fallback = ""
    if engine == "fast":
        # a run it cannot cover by its configuration is not built for it
        fast = (fast_unsupported(rs.mode, rs.controller_config)
                or run_fast(_loop_parts(rs, rate), stray, stop_on_divergence, rate.every))
        if isinstance(fast, FastRun):
            return _finish(rs, dt, fast.steps, fast.arrays, fast.criterion, "fast")
        # not covered: the reference runs, with fresh objects, and the metrics say why
        fallback = f"the fast engine does not cover this run: {fast}"
    _, plant, _, traj, ctl, criterion, monitor, n = _loop_parts(rs, rate)
    rec = {
        k: np.zeros((n, 3))
        for k in (
            "desired_pose",
            "actual_pose",
            "estimated_pose",
            "desired_velocity",
            "actual_velocity",
            "pose_error",
            "velocity_error",
            "torque",
            "applied_torque",
            "disturbance",
            "disturbance_estimate",
            "inertia_estimate",
        )
    }
    saturated = np.zeros(n, dtype=bool)
    near = np.zeros(n, dtype=bool)
    margin = np.zeros(n)
    for k in range(n):
        t = k * dt
        s = plant.sensors()  # at t_k: measured joints and ground truth
        sample = ActuatorSample(
            s.joint_position, s.joint_velocity, s.joint_acceleration, s.joint_effort
        )
        ref = traj.setpoint(t)
        if rate.is_sample(k):  # else the last output is held (zero-order hold)
            out = ctl.update(t, sample, ref)
        stray_tau = None if stray is None else stray.torque_at(k)
        res = plant.step(out.torque if stray_tau is None else stray_tau)  # held over [t_k, t_k+1]
        rec["desired_pose"][k], rec["desired_velocity"][k] = ref.pose, ref.velocity
        rec["actual_pose"][k], rec["actual_velocity"][k] = s.pose, s.pose_dot
        rec["estimated_pose"][k] = out.pose_estimate
        rec["pose_error"][k], rec["velocity_error"][k] = out.pose_error, out.velocity_error
        rec["torque"][k], rec["applied_torque"][k] = out.torque, res.applied_torque
        rec["disturbance"][k] = s.disturbance
        rec["disturbance_estimate"][k] = out.disturbance_estimate
        rec["inertia_estimate"][k] = out.inertia_estimate
        saturated[k] = out.saturated or bool(res.saturated)
        near[k], margin[k] = out.near_singularity, out.singularity_margin
        if (
            divergence_step(
                monitor, rec["desired_pose"][k], rec["actual_pose"][k], bool(saturated[k])
            )
            and stop_on_divergence
        ):
            n = k + 1
            rec = {key: v[:n] for key, v in rec.items()}
            saturated, near, margin = saturated[:n], near[:n], margin[:n]
            break
    arrays = {**rec, "saturated": saturated, "near_singularity": near, "singularity_margin": margin}
    trace, metrics = _finish(rs, dt, n, arrays, criterion, "reference", fallback)
    if not rs.law.builtin:  # the plug-in boundary's verdict on the law
        metrics["law_faults"] = int(ctl.law_faults)
        metrics["law_fault"] = ctl.first_law_fault
    return trace, metrics


def _finish(
    rs: ResolvedScenario,
    dt: float,
    n: int,
    arrays: dict[str, np.ndarray],
    criterion: DivergenceCriterion,
    engine: str,
    fallback: str = "",
) -> tuple[Trace, dict[str, Any]]:
    """The Trace of n recorded steps (arrays: the Trace's fields but t) and its metrics, with the
    engine that ran and the reason of a fallback to the reference ('' if none)."""
    trace = Trace(t=np.arange(n) * dt, mode=rs.mode, engine=engine, **arrays)
    metrics = compute_metrics(trace, afc=rs.law.afc, criterion=criterion)
    spec = rs.law.compiled
    if spec is not None and spec.adaptive:  # the online IN's final value, convergence
        (
            metrics["inertia_final"],
            metrics["inertia_convergence_s"],
            metrics["inertia_outside_fraction"],
        ) = convergence_time(trace.t, arrays["inertia_estimate"])
    metrics["engine"], metrics["engine_fallback"] = engine, fallback
    return trace, metrics


def divergence_step(
    monitor: DivergenceMonitor, desired_pose: np.ndarray, actual_pose: np.ndarray, saturated: bool
) -> str:
    """Feed one step to ``monitor``: desired and actual (ground-truth) pose (3,) [m, m, rad] at t_k
    and whether a torque was clipped in that step; returns the divergence reason ('' if none).

    The errors are computed as ``tracking_metrics`` computes them, so the verdict of a stopped run
    equals its metrics' verdict. The cell can stop a diverged run the same way: one monitor
    (``DivergenceMonitor(load_divergence_criterion(scenario.divergence_overrides))``) fed each new
    simulator step, and the simulator stopped when this returns a reason.
    """
    pos_err, phi_err = step_errors(desired_pose, actual_pose)
    return monitor.update(pos_err, phi_err, bool(saturated))


def compute_metrics(
    trace: Trace, afc: bool, settle: float = 0.5, criterion: DivergenceCriterion | None = None
) -> dict[str, Any]:
    """Tracking metrics of a trace (errors: desired minus ground truth at t_k).

    rms_pos_err_m, max_pos_err_m: Cartesian position-error norm [m]; rms_phi_err_rad;
    peak_torque_nm, rms_torque_nm: per joint (3 values) of the commanded torque; saturated_steps;
    dist_rms_nm: RMS of the applied disturbance's norm [N m]; dist_est_rms_err_nm: RMS of the norm
    of (estimate - applied) at the same t_k after ``settle`` s (AFC modes only, else None). The
    estimate at t_k comes from the torque held up to t_k and the acceleration measured at t_k, so
    it refers to the disturbance at t_k. diverged, diverged_reason: the divergence verdict
    (criterion None: config/divergence.yaml).
    """
    return tracking_metrics(
        trace.t,
        trace.desired_pose,
        trace.actual_pose,
        trace.torque,
        trace.saturated,
        disturbance=trace.disturbance,
        disturbance_estimate=trace.disturbance_estimate,
        afc=afc,
        settle=settle,
        criterion=criterion,
    )


def paper_table(
    duration: float | None = None,
    modes: Sequence[str] = ("rac", "flrac", "flrac_afc", "rac_afc"),
    disturbances: Sequence[str] = PAPER_DISTURBANCES,
    engine: str = DEFAULT_ENGINE,
) -> dict[str, dict[str, Any]]:
    """Metrics keyed '<mode>/<disturbance>' for every mode and named disturbance; duration [s]
    (None: the scenario default, the path's duration in trajectory.yaml); engine: run_closed_loop's
    (each run's metrics name the engine that ran)."""
    table = {}
    for mode in modes:
        for dname in disturbances:
            extra = {} if duration is None else {"duration": duration}
            _, metrics = run_closed_loop(
                make_scenario(mode=mode, disturbance=dname, name=f"{mode}/{dname}", **extra),
                engine=engine,
            )
            table[f"{mode}/{dname}"] = metrics
    return table


def derive_ranges_from_rac(
    duration: float | None = None, engine: str = DEFAULT_ENGINE
) -> np.ndarray:
    """Fuzzy normalisation ranges e_max (3,) [m, m, rad] from the linear RAC run with the paper's
    harmonic disturbance (rrr3_control.fuzzy.derive_error_ranges on the controller's errors);
    duration [s] (None: the path's duration); engine: run_closed_loop's."""
    cfg = load_controller_config()
    extra = {} if duration is None else {"duration": duration}
    trace, _ = run_closed_loop(
        make_scenario(mode="rac", disturbance="harmonic", **extra), cfg, engine=engine
    )
    return derive_error_ranges(trace.pose_error, trace.velocity_error, cfg.kp, cfg.kd)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="ROS-free closed loop of the 3-RRR cell")
    sub = parser.add_subparsers(dest="cmd", required=True)
    p_table = sub.add_parser(
        "table", help="RMS tracking error of every mode with and without the harmonic disturbance"
    )
    p_table.add_argument(
        "--duration", type=float, default=None, help="[s]; default: the path's (trajectory.yaml)"
    )
    p_table.add_argument("--json", type=Path, default=None, help="also write the metrics here")
    p_rng = sub.add_parser(
        "derive-ranges", help="fuzzy normalisation ranges from the linear RAC run"
    )
    p_rng.add_argument(
        "--duration", type=float, default=None, help="[s]; default: the path's (trajectory.yaml)"
    )
    p_run = sub.add_parser(
        "run", help="run one scenario (packaged name or YAML file) and print its metrics"
    )
    p_run.add_argument("scenario")
    for p in (p_table, p_rng, p_run):
        p.add_argument(
            "--engine",
            choices=ENGINES,
            default=DEFAULT_ENGINE,
            help=f"the closed loop's engine (default {DEFAULT_ENGINE}; where it does not cover a "
            "run, the reference runs it and the metrics say so)",
        )
    args = parser.parse_args(argv)
    if args.cmd == "table":
        t0 = time.perf_counter()
        table = paper_table(args.duration, engine=args.engine)
        ran = {k: _engine_cell(m) for k, m in table.items()}
        print(format_metrics_table(table, extra={"engine": ran}))
        for k, m in table.items():
            if m["engine_fallback"]:
                print(f"{k}: {m['engine_fallback']}; the reference ran")
        print(f"wall time {time.perf_counter() - t0:.1f} s")
        if args.json:
            args.json.write_text(json.dumps(table, indent=2))
    elif args.cmd == "derive-ranges":
        e_max = derive_ranges_from_rac(args.duration, engine=args.engine)
        print("fuzzy_e_max:", json.dumps([float(f"{v:.4g}") for v in e_max]))
    else:
        _, metrics = run_closed_loop(resolve(args.scenario), engine=args.engine)
        print(json.dumps(metrics, indent=2))
    return 0


def _engine_cell(metrics: Mapping[str, Any]) -> str:
    """The table's engine column: the engine that ran, '(fallback)' when it was not the one
    asked for."""
    return metrics["engine"] + (" (fallback)" if metrics["engine_fallback"] else "")


if __name__ == "__main__":
    sys.exit(main())
