"""Robot parameters of the 3-RRR manipulator, loaded from ``config/robot.yaml``.

``RobotParams`` is a frozen dataclass; the YAML shipped with the package holds the paper's values
(Appendix A: l1 = 0.4, l2 = 0.6, l3 = 0.4 m, motors at A.9-A.10, offsets A.6-A.8; masses and
inertias of the seven moving bodies).  All lengths in m, masses in kg, inertias in kg m^2,
angles in rad.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ParameterError
from .schema import Schema, check_fields, file_values, load_schema
from .yaml_files import read_yaml

__all__ = ["RobotParams", "load_robot_params", "default_robot_yaml", "robot_schema",
           "INERTIA_REFERENCES"]

#: accepted values of ``inertia_reference_active`` / ``inertia_reference_passive``
INERTIA_REFERENCES = ("centroidal", "proximal")

_SCHEMA: list = []


def robot_schema() -> Schema:
    """The schema of RobotParams (config/robot.yaml), read once."""
    if not _SCHEMA:
        _SCHEMA.append(load_schema("rrr3_model", "robot"))
    return _SCHEMA[0]


_TRIPLES = (
    "base_x",
    "base_y",
    "platform_joint_offsets",
    "active_link_mass",
    "active_link_inertia",
    "passive_link_mass",
    "passive_link_inertia",
    "working_modes",
    "home_pose",
)


def _triple(name: str, value: Any, kind: type = float) -> tuple:
    try:
        out = tuple(kind(v) for v in value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be a list of 3 numbers, got {value!r}") from exc
    if len(out) != 3:
        raise ParameterError(f"{name} must have 3 entries, got {len(out)}: {value!r}")
    return out


@dataclass(frozen=True)
class RobotParams:
    """Geometry and inertia of the 3-RRR manipulator (immutable).

    Attributes
    ----------
    l1, l2, l3 : float
        Active link, passive link, platform centre-to-joint length [m].
    base_x, base_y : (3,) tuple
        Motor positions x_oi, y_oi [m] (A.9-A.10).
    platform_joint_offsets : (3,) tuple
        phi_i - phi [rad] (A.6-A.8).
    active_link_mass, active_link_inertia : (3,) tuple
        Bodies 1-3 [kg], [kg m^2] as printed (see ``inertia_reference_active``).
    passive_link_mass, passive_link_inertia : (3,) tuple
        Bodies 4-6 [kg], [kg m^2] as printed (see ``inertia_reference_passive``).
    platform_mass, platform_inertia : float
        Body 7 [kg], [kg m^2] about the platform centre (its centre of mass).
    inertia_reference_active, inertia_reference_passive : str
        'centroidal' or 'proximal' (printed value about the base-side joint).
    gravity : (2,) tuple
        Gravity acceleration in the plane [m/s^2]; (0, 0) for a horizontal plane.
    working_modes : (3,) tuple of +1/-1
        Sign in A.1 per leg: theta_i = alpha_i + mode_i * psi_i.
    home_pose : (3,) tuple
        Butterfly centre (x_p0, y_p0, phi_0) [m, m, rad].
    """

    l1: float
    l2: float
    l3: float
    base_x: tuple[float, float, float]
    base_y: tuple[float, float, float]
    platform_joint_offsets: tuple[float, float, float]
    active_link_mass: tuple[float, float, float]
    active_link_inertia: tuple[float, float, float]
    passive_link_mass: tuple[float, float, float]
    passive_link_inertia: tuple[float, float, float]
    platform_mass: float
    platform_inertia: float
    inertia_reference_active: str
    inertia_reference_passive: str
    gravity: tuple[float, float]
    working_modes: tuple[int, int, int]
    home_pose: tuple[float, float, float]

    def __post_init__(self) -> None:
        for name in _TRIPLES:
            kind = int if name == "working_modes" else float
            object.__setattr__(self, name, _triple(name, getattr(self, name), kind))
        try:
            object.__setattr__(self, "gravity", tuple(float(v) for v in self.gravity))
        except (TypeError, ValueError) as exc:
            raise ParameterError(
                f"gravity must be 2 numbers (in-plane), got {self.gravity!r}") from exc
        # types, sizes, finiteness, bounds and choices: the schema (config/robot.yaml)
        check_fields(self, robot_schema(), ParameterError)
        if any(m not in (1, -1) for m in self.working_modes):
            raise ParameterError(
                f"working_modes must be +1 or -1 per leg, got {self.working_modes!r}"
            )
        # the centroidal inertias must be positive whatever the reading
        _ = self.active_link_centroidal_inertia, self.passive_link_centroidal_inertia

    # ---- derived quantities -------------------------------------------------------------------
    @property
    def base_positions(self) -> np.ndarray:
        """(3, 2) motor positions [m] (A.9-A.10)."""
        return np.column_stack([self.base_x, self.base_y]).astype(float)

    @property
    def active_angle_centres(self) -> np.ndarray:
        """(3,) direction [rad] from each motor to the base centroid: theta_i is reported in
        [c_i - pi, c_i + pi), so the branch cut is the link pointing straight away from the centre
        (outside the useful workspace) and the angles stay continuous along the path."""
        d = self.base_positions.mean(axis=0) - self.base_positions
        return np.arctan2(d[:, 1], d[:, 0])

    def _centroidal(self, masses: Any, inertias: Any, length: Any, reference: str,
                    what: str) -> np.ndarray:
        inertia = np.asarray(inertias, dtype=float)
        if reference == "proximal":
            inertia = inertia - np.asarray(masses, dtype=float) * (0.5 * length) ** 2
        if np.any(inertia <= 0.0):
            raise ParameterError(
                f"{what} inertias {tuple(inertias)} read as '{reference}' give a non-positive "
                f"centroidal inertia {tuple(inertia)}: choose the other inertia reference"
            )
        return inertia

    @property
    def active_link_centroidal_inertia(self) -> np.ndarray:
        """(3,) centroidal inertias of the active links [kg m^2] (centre of mass at l1/2)."""
        return self._centroidal(
            self.active_link_mass,
            self.active_link_inertia,
            self.l1,
            self.inertia_reference_active,
            "active link",
        )

    @property
    def passive_link_centroidal_inertia(self) -> np.ndarray:
        """(3,) centroidal inertias of the passive links [kg m^2] (centre of mass at l2/2)."""
        return self._centroidal(
            self.passive_link_mass,
            self.passive_link_inertia,
            self.l2,
            self.inertia_reference_passive,
            "passive link",
        )

    def to_dict(self) -> dict:
        """Flat dict with the YAML's keys (lists for triples): valid ROS 2 parameter values."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    def replace(self, **overrides: Any) -> RobotParams:
        """A copy with some fields replaced (validated again)."""
        return dataclasses.replace(self, **overrides)


def default_robot_yaml() -> Path:
    """Path of the ``config/robot.yaml`` shipped inside the package."""
    return Path(str(resources.files("rrr3_model").joinpath("config", "robot.yaml")))


def load_robot_params(path: str | Path | None = None, **overrides: Any) -> RobotParams:
    """Load ``RobotParams`` from a YAML file (default: the packaged ``config/robot.yaml``).

    ``overrides`` replace single keys (e.g. ``gravity=(0, -9.81)``); unknown keys raise
    ``ParameterError``. The packaged robot without overrides is built once per process (from the
    schema, itself read once) and shared: RobotParams is immutable (a sweep row asked for it six
    times, 2 ms each, mostly validation).
    """
    if path is None and not overrides:
        if not _DEFAULT_ROBOT:
            _DEFAULT_ROBOT.append(_load_robot_params(None, {}))
        return _DEFAULT_ROBOT[0]
    return _load_robot_params(path, overrides)


_DEFAULT_ROBOT: list = []


def _load_robot_params(path: str | Path | None, overrides: Mapping[str, Any]
                       ) -> RobotParams:
    """load_robot_params without the shared default."""
    if path is None:
        data: dict = dict(robot_schema().defaults)
    else:
        path = Path(path)
        try:
            raw = read_yaml(path)
        except OSError as exc:
            raise ParameterError(f"cannot read robot parameters from {path}: {exc}") from exc
        if not isinstance(raw, Mapping):
            raise ParameterError(f"{path} does not hold a mapping of parameters")
        data = file_values(raw)
    data.update(overrides)
    names = {f.name for f in dataclasses.fields(RobotParams)}
    unknown = sorted(set(data) - names)
    missing = sorted(names - set(data))
    where = default_robot_yaml() if path is None else path
    if unknown:
        raise ParameterError(f"unknown robot parameter(s) {unknown} (from {where} or overrides)")
    if missing:
        raise ParameterError(f"missing robot parameter(s) {missing} in {where}")
    return RobotParams(**data)
