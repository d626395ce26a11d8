"""The butterfly path of the paper (Eq. 33-34) with analytic velocity and acceleration.

    x(t)   = x_p0 + A cos(w_x t)          x'(t) = -A w_x sin(w_x t)     x''(t) = -A w_x^2 cos(w_x t)
    y(t)   = y_p0 + A sin(w_y t)          y'(t) =  A w_y cos(w_y t)     y''(t) = -A w_y^2 sin(w_y t)
    phi(t) = phi_0                         phi' = 0                      phi'' = 0

for 0 <= t <= duration. After the duration the final pose is held with zero velocity and
acceleration (``hold_after_end``; the paper stops at 5 s). Poses are [x, y, phi] in [m, m, rad].
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml

from rrr3_model.schema import Schema, check_fields, file_values, load_schema
from rrr3_model.yaml_files import read_yaml

from .errors import ControlConfigError, TrajectoryError

__all__ = [
    "Setpoint",
    "ButterflyParams",
    "ButterflyTrajectory",
    "PathCheck",
    "load_trajectory_params",
    "trajectory_schema",
    "min_singularity_margin",
]


class Setpoint(NamedTuple):
    """Desired platform motion at one instant: pose [m, m, rad], velocity [m/s, m/s, rad/s],
    acceleration [m/s^2, m/s^2, rad/s^2]; each shape (3,)."""

    pose: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


@dataclass(frozen=True)
class ButterflyParams:
    """Butterfly path parameters (Eq. 33-34). No defaults here: build it with
    ``load_trajectory_params`` (config/trajectory.yaml; the home pose from robot.yaml).

    home_pose: (x_p0, y_p0, phi_0) [m, m, rad]; amplitude A [m]; omega_x, omega_y [rad/s];
    duration [s]; hold_after_end: hold the final pose (zero velocity/acceleration) after duration;
    check_samples, check_margin: sampling and minimum normalised singularity margin of check_path.
    """

    home_pose: tuple[float, float, float]
    amplitude: float
    omega_x: float
    omega_y: float
    duration: float
    hold_after_end: bool
    check_samples: int
    check_margin: float

    def __post_init__(self) -> None:
        home = np.asarray(self.home_pose, dtype=float)
        if home.shape != (3,) or not np.all(np.isfinite(home)):
            raise ControlConfigError(
                f"trajectory: home_pose must be three finite numbers, got {self.home_pose!r}"
            )
        object.__setattr__(self, "home_pose", tuple(float(v) for v in home))
        try:
            for name in ("amplitude", "omega_x", "omega_y", "duration", "check_margin"):
                object.__setattr__(self, name, float(getattr(self, name)))
        except (TypeError, ValueError) as exc:
            raise ControlConfigError(f"trajectory: a parameter is not a number: {exc}") from exc
        # types, finiteness, bounds: the schema (config/trajectory.yaml)
        check_fields(self, trajectory_schema(), ControlConfigError, "trajectory: ")


_SCHEMA: list = []


def trajectory_schema() -> Schema:
    """The schema of ButterflyParams (config/trajectory.yaml), read once."""
    if not _SCHEMA:
        _SCHEMA.append(load_schema("rrr3_control", "trajectory"))
    return _SCHEMA[0]


def _default_yaml() -> Path:
    return Path(str(resources.files("rrr3_control") / "config" / "trajectory.yaml"))


def load_trajectory_params(
    path: str | Path | None = None,
    robot_params: Any = None,
    overrides: Mapping[str, Any] | None = None,
) -> ButterflyParams:
    """Load ButterflyParams from YAML (default: the packaged config/trajectory.yaml).

    The home pose comes from ``overrides['home_pose']`` if given, else from
    ``robot_params.home_pose``
    (rrr3_model.params.load_robot_params() when robot_params is None).
    """
    if path is None:
        data = dict(trajectory_schema().defaults)
        if not data["home_pose"]:  # [] in trajectory.yaml: the robot's home pose
            del data["home_pose"]
    else:
        path = Path(path)
        try:
            data = file_values(read_yaml(path) or {})
        except (OSError, yaml.YAMLError) as exc:
            raise ControlConfigError(f"trajectory: cannot read {path}: {exc}") from exc
    data.update(dict(overrides or {}))
    if "home_pose" not in data:
        if robot_params is None:
            from rrr3_model.params import load_robot_params

            robot_params = load_robot_params()
        data["home_pose"] = tuple(robot_params.home_pose)
    known = {f.name for f in dataclasses.fields(ButterflyParams)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ControlConfigError(
            f"trajectory: unknown parameter(s) {unknown}; known: {sorted(known)}"
        )
    missing = sorted(known - set(data))
    if missing:
        raise ControlConfigError(
            f"trajectory: {path or _default_yaml()} lacks parameter(s) {missing}"
        )
    return ButterflyParams(**data)


class PathCheck(NamedTuple):
    """Result of check_path: the smallest margin along the path [-] and the time it occurs [s]."""

    min_margin: float
    t_min: float


def min_singularity_margin(model: Any, pose: np.ndarray) -> float:
    """Smallest normalised margin of both singularity kinds at ``pose`` (shape (3,)) [-].

    Accepts whatever rrr3_model's ``singularity_margins`` returns: a mapping, a named tuple, a
    dataclass or an array of margins.
    """
    m = model.singularity_margins(np.asarray(pose, dtype=float))
    if isinstance(m, Mapping):
        values = list(m.values())
    elif dataclasses.is_dataclass(m) and not isinstance(m, type):
        values = list(dataclasses.astuple(m))
    else:
        values = list(np.ravel(np.asarray(m, dtype=float)))
    return float(np.min(np.asarray(values, dtype=float)))


def _butterfly(tt: Any, a: float, wx: float, wy: float) -> Any:
    """Eq. 33-34 about the home pose at time(s) tt [s] (a float or an array): the (x, y) offsets
    of pose, velocity and acceleration, ((px, py), (vx, vy), (ax, ay)), each like tt."""
    cx, sx, cy, sy = np.cos(wx * tt), np.sin(wx * tt), np.cos(wy * tt), np.sin(wy * tt)
    return (a * cx, a * sy), (-a * wx * sx, a * wy * cy), (-a * wx * wx * cx, -a * wy * wy * sy)


class ButterflyTrajectory:
    """The butterfly of Eq. 33-34; ``setpoint(t)`` gives pose, velocity and acceleration."""

    def __init__(self, params: ButterflyParams):
        self.params = params
        self._home = np.asarray(params.home_pose, dtype=float)

    @property
    def duration(self) -> float:
        """Length of the moving part of the path [s]."""
        return self.params.duration

    def setpoint(self, t: float) -> Setpoint:
        """Desired motion at time t [s] (t >= 0); arrays of shape (3,)."""
        t = float(t)
        if not np.isfinite(t) or t < 0.0:
            raise TrajectoryError(f"trajectory: time must be finite and >= 0, got {t}")
        p = self.params
        hold = p.hold_after_end and t > p.duration
        tt = p.duration if hold else t
        (px, py), (vx, vy), (ax, ay) = _butterfly(tt, p.amplitude, p.omega_x, p.omega_y)
        pose = self._home + np.array([px, py, 0.0])  # Eq. 33-34
        if hold:
            return Setpoint(pose, np.zeros(3), np.zeros(3))
        vel = np.array([vx, vy, 0.0])
        acc = np.array([ax, ay, 0.0])
        return Setpoint(pose, vel, acc)

    def motion(self, times: np.ndarray) -> Setpoint:
        """``setpoint`` at many times (N,) [s] (finite, >= 0) at once, vectorised (the same
        formula, ``_butterfly``; numpy's sin and cos on arrays may differ from the scalar calls in
        the last bit); arrays of shape (N, 3). The compiled closed loop's setpoints."""
        t = np.asarray(times, dtype=float)
        if not (np.all(np.isfinite(t)) and np.all(t >= 0.0)):
            raise TrajectoryError("trajectory: times must be finite and >= 0")
        p = self.params
        hold = (t > p.duration) if p.hold_after_end else np.zeros(t.shape, dtype=bool)
        tt = np.where(hold, p.duration, t)
        (px, py), (vx, vy), (ax, ay) = _butterfly(tt, p.amplitude, p.omega_x, p.omega_y)
        zero = np.zeros(t.shape)
        pose = self._home[None, :] + np.stack([px, py, zero], axis=1)
        moving = ~hold[:, None]
        vel = np.where(moving, np.stack([vx, vy, zero], axis=1), 0.0)
        acc = np.where(moving, np.stack([ax, ay, zero], axis=1), 0.0)
        return Setpoint(pose, vel, acc)

    def sample(self, times: np.ndarray) -> Setpoint:
        """Setpoints at many times; arrays of shape (N, 3)."""
        sps = [self.setpoint(t) for t in np.asarray(times, dtype=float)]
        return Setpoint(*(np.array([getattr(s, f) for s in sps]) for f in Setpoint._fields))

    def check_path(
        self, model: Any, margin: float | None = None, samples: int | None = None
    ) -> PathCheck:
        """Verify the whole path is reachable and clear of both singularity kinds by ``margin``.

        model: an rrr3_model.model.Rrr3Model (inverse_kinematics, singularity_margins).
        Raises TrajectoryError naming the first offending time and pose; returns PathCheck.
        """
        from rrr3_model.errors import ModelError

        margin = self.params.check_margin if margin is None else float(margin)
        n = self.params.check_samples if samples is None else int(samples)
        worst, t_worst = np.inf, 0.0
        for t in np.linspace(0.0, self.params.duration, n):
            pose = self.setpoint(t).pose
            try:
                theta = np.asarray(model.inverse_kinematics(pose), dtype=float)
                m = min_singularity_margin(model, pose)
            except ModelError as exc:
                raise TrajectoryError(
                    f"butterfly path: pose {pose.round(4).tolist()} at t = {t:.3f} s is not "
                    f"reachable: {exc}"
                ) from exc
            if not np.all(np.isfinite(theta)) or not np.isfinite(m):
                raise TrajectoryError(
                    f"butterfly path: non-finite joint angles or margin at t = {t:.3f} s, pose "
                    f"{pose.round(4).tolist()}"
                )
            if m < margin:
                raise TrajectoryError(
                    f"butterfly path: singularity margin {m:.4f} < {margin:.4f} at t = {t:.3f} s, "
                    f"pose {pose.round(4).tolist()}"
                )
            if m < worst:
                worst, t_worst = m, float(t)
        return PathCheck(float(worst), t_worst)
