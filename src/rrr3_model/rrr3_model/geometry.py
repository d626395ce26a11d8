"""Mechanism geometry of the 3-RRR for drawing it: motors, elbows, platform joints, links.

The points come from the kinematics' own functions (``kinematics.elbows``,
``kinematics.platform_joints``, ``kinematics.inverse_kinematics``): nothing is derived twice, so
the markers (rrr3_common.visualization) and the animation (rrr3_study.animation) draw exactly
the robot the model computes. Conventions of docs/kinematics.md:

* motors O_i (3, 2) [m] (A.9-A.10), the base triangle O_1 O_2 O_3;
* elbows E_i = O_i + l1 (cos theta_i, sin theta_i) (3, 2) [m]: active link i is O_i -> E_i;
* platform joints P_i = (x, y) - l3 (cos phi_i, sin phi_i) (3, 2) [m] (A.4-A.5): passive link i
  is E_i -> P_i, the platform triangle P_1 P_2 P_3, its centre the pose point (x, y).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from . import kinematics as kin
from .params import RobotParams

__all__ = ["MechanismGeometry", "mechanism_geometry", "mechanism_geometry_series"]


class MechanismGeometry(NamedTuple):
    """Where the bodies of the mechanism are at one instant (all in the world plane, [m]).

    motors (3, 2): O_i; elbows (3, 2): E_i; platform_joints (3, 2): P_i; centre (2,): platform
    centre (x, y); theta (3,) [rad]: the active angles the elbows were placed with; phi [rad]:
    platform orientation.
    """

    motors: np.ndarray
    elbows: np.ndarray
    platform_joints: np.ndarray
    centre: np.ndarray
    theta: np.ndarray
    phi: float | np.ndarray  # (N,) from mechanism_geometry_series

    @property
    def active_links(self) -> np.ndarray:
        """(3, 2, 2) segments [[O_i], [E_i]] of the active links [m]."""
        return np.stack([self.motors, self.elbows], axis=1)

    @property
    def passive_links(self) -> np.ndarray:
        """(3, 2, 2) segments [[E_i], [P_i]] of the passive links [m]."""
        return np.stack([self.elbows, self.platform_joints], axis=1)


def mechanism_geometry(params: RobotParams, pose: ArrayLike,
                       theta: ArrayLike | None = None) -> MechanismGeometry:
    """The ``MechanismGeometry`` at pose (3,) = (x, y, phi) [m, m, rad].

    theta (3,) [rad]: the active joint angles (e.g. the measured ones); default the inverse
    kinematics of pose in the configured working modes (raises ``UnreachablePoseError`` when a
    leg cannot reach). With a measured theta the passive links close to l2 only as well as pose
    and theta agree (the simulator's do to rounding).
    """
    pose = np.asarray(pose, dtype=float)
    th = kin.inverse_kinematics(params, pose) if theta is None else np.asarray(theta, dtype=float)
    return MechanismGeometry(params.base_positions, kin.elbows(params, th),
                             kin.platform_joints(params, pose), pose[:2].copy(), th.copy(),
                             float(pose[2]))


def mechanism_geometry_series(params: RobotParams, poses: ArrayLike,
                              thetas: np.ndarray | None = None) -> MechanismGeometry:
    """The geometry along a motion: poses (N, 3), optional thetas (N, 3) [rad].

    Returns a ``MechanismGeometry`` whose fields carry a leading axis N: motors (3, 2) (fixed),
    elbows and platform_joints (N, 3, 2), centre (N, 2), theta (N, 3), phi (N,) (not a float);
    row k equals ``mechanism_geometry(params, poses[k], thetas[k])``.
    """
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    rows = [mechanism_geometry(params, p, None if thetas is None else thetas[k])
            for k, p in enumerate(poses)]
    return MechanismGeometry(params.base_positions,
                             np.array([g.elbows for g in rows]).reshape(-1, 3, 2),
                             np.array([g.platform_joints for g in rows]).reshape(-1, 3, 2),
                             poses[:, :2].copy(), np.array([g.theta for g in rows]).reshape(-1, 3),
                             poses[:, 2].copy())
