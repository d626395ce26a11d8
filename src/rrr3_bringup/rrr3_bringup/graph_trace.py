"""The run of the ROS graph as a ``closed_loop.Trace``: the simulator's and the controller's
per-step histories merged on the step index (pure numpy, no ROS).

The simulator's history (``SimulatorNode.history()``) gives the ground truth at each step k:
t (N,), pose, pose_dot, disturbance, applied_torque (N, 3), saturated (N,). The controller's
(``ControllerNode.history()``) gives, per answered sample: step (M,), torque, pose_estimate,
pose_error, velocity_error, disturbance_estimate, desired_pose, desired_velocity (M, 3),
saturated, near_singularity, singularity_margin (M,). In lockstep every step has its answer
(M = N); in realtime some steps have none (the simulator held the last command or the watchdog
zero): there the desired motion is the path's own at t_k, the commanded torque the applied one,
the controller's estimates NaN (unknown, not invented).

``DivergenceWatch`` applies the closed loop's divergence stop (``closed_loop.divergence_step``) to
the growing histories of a running graph, step by step, with the same desired pose and saturation
flag as ``trace_from_histories`` gives that step; ``truncate_trace`` cuts a trace after the step
the watch flagged, as the ROS-free loop ends its own.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rrr3_study.closed_loop import Trace, divergence_step
from rrr3_study.divergence import DivergenceCriterion, DivergenceMonitor

from .errors import CellError

__all__ = ["trace_from_histories", "DivergenceWatch", "truncate_trace"]

_CONTROLLER_COLUMNS = (("desired_pose", "desired_pose"), ("desired_velocity", "desired_velocity"),
                       ("estimated_pose", "pose_estimate"), ("pose_error", "pose_error"),
                       ("velocity_error", "velocity_error"), ("torque", "torque"),
                       ("disturbance_estimate", "disturbance_estimate"))


def trace_from_histories(sim: Mapping[str, np.ndarray], ctl: Mapping[str, np.ndarray], trajectory,
                         mode: str) -> Trace:
    """Trace over the simulator's N steps from the histories ``sim`` and ``ctl`` (module docstring).

    trajectory: the run's desired path (``setpoint(t)`` with ``pose``, ``velocity``), used where the
    controller did not answer; mode: the controller's mode at the end. Raises CellError when the
    histories do not fit together (shapes, steps outside 0..N-1, a step answered twice).
    """
    t = np.asarray(sim["t"], dtype=float)
    n = t.shape[0]
    shaped = {k: np.asarray(sim[k], dtype=float).reshape(n, 3) for k in ("pose", "pose_dot",
                                                                         "disturbance",
                                                                         "applied_torque")}
    sim_sat = np.asarray(sim["saturated"], dtype=bool).reshape(n)
    cols: dict[str, Any] = {dst: np.full((n, 3), np.nan) for dst, _ in _CONTROLLER_COLUMNS}
    sat = np.zeros(n, dtype=bool)
    near = np.zeros(n, dtype=bool)
    margin = np.full(n, np.nan)
    steps = np.asarray(ctl.get("step", ()), dtype=np.int64)
    if steps.size:
        # the controller may have answered the sample of step N (after the simulator's last step)
        ok = (steps >= 0) & (steps < n)
        if np.any(steps < 0) or np.unique(steps).size != steps.size:
            raise CellError("graph trace: controller steps must be distinct and >= 0, got "
                            f"{steps.tolist()[:20]}")
        idx = steps[ok]
        for dst, src in _CONTROLLER_COLUMNS:
            values = np.asarray(ctl[src], dtype=float)
            if values.shape != (steps.size, 3):
                raise CellError(f"graph trace: controller {src} has shape {values.shape}, expected "
                                f"{(steps.size, 3)}")
            cols[dst][idx] = values[ok]
        sat[idx] = np.asarray(ctl["saturated"], dtype=bool)[ok]
        near[idx] = np.asarray(ctl["near_singularity"], dtype=bool)[ok]
        margin[idx] = np.asarray(ctl["singularity_margin"], dtype=float)[ok]
    for k in np.flatnonzero(np.isnan(cols["desired_pose"][:, 0])):  # no answer: the path's own
        sp = trajectory.setpoint(t[k])
        cols["desired_pose"][k], cols["desired_velocity"][k] = sp.pose, sp.velocity
    missing = np.isnan(cols["torque"][:, 0])
    cols["torque"][missing] = shaped["applied_torque"][missing]
    return Trace(t=t, actual_pose=shaped["pose"], actual_velocity=shaped["pose_dot"],
                 applied_torque=shaped["applied_torque"], disturbance=shaped["disturbance"],
                 saturated=sat | sim_sat, near_singularity=near, singularity_margin=margin,
                 mode=mode, **cols)


def truncate_trace(trace: Trace, n: int) -> Trace:
    """The first ``n`` steps of ``trace`` (every per-step array cut to n rows)."""
    cut = {f.name: (getattr(trace, f.name)[:n] if isinstance(getattr(trace, f.name), np.ndarray)
                    else getattr(trace, f.name)) for f in dataclasses.fields(trace)}
    return Trace(**cut)


class DivergenceWatch:
    """The divergence stop of a running graph (the ROS-free loop's, rrr3_study.closed_loop).

    ``check(sim_rows, ctl_rows)`` takes the simulator's and the controller's live history rows
    (``history_rows()``: lists that grow as the graph steps; the keys of trace_from_histories'
    ``sim`` and ``ctl``) and feeds every step the simulator completed since the last call to one
    DivergenceMonitor of ``criterion``: the desired pose the controller used for that step (the
    path's own at t_k where it did not answer), the ground-truth pose at t_k, and the step's
    saturation (controller or plant). Returns the reason at the first diverged step ('' until
    then); ``stop_step`` is that step (None before), after which the graph's trace is to end
    (``truncate_trace(trace, stop_step + 1)``). Steps after it are not checked.
    """

    def __init__(self, criterion: DivergenceCriterion, trajectory):
        self.criterion = criterion
        self.monitor = DivergenceMonitor(criterion)
        self.trajectory = trajectory
        self.reason = ""
        self.stop_step: int | None = None
        self._k = 0         # the next simulator step to check
        self._j = 0         # the next controller row to index
        self._rows: dict[int, int] = {}  # step -> controller row

    def check(self, sim_rows: Mapping[str, Sequence[Any]],
              ctl_rows: Mapping[str, Sequence[Any]]) -> str:
        if self.stop_step is not None:
            return self.reason
        steps = ctl_rows.get("step", ())
        while self._j < len(steps):
            self._rows.setdefault(int(steps[self._j]), self._j)
            self._j += 1
        n = len(sim_rows["t"])
        while self._k < n:
            k = self._k
            self._k += 1
            j = self._rows.get(k)
            des = None if j is None else np.asarray(ctl_rows["desired_pose"][j], dtype=float)
            if des is None or np.isnan(des[0]):
                des = self.trajectory.setpoint(float(sim_rows["t"][k])).pose
            sat = bool(sim_rows["saturated"][k]) or (j is not None
                                                     and bool(ctl_rows["saturated"][j]))
            reason = divergence_step(self.monitor, des, sim_rows["pose"][k], sat)
            if reason:
                self.reason, self.stop_step = reason, k
                return reason
        return ""
