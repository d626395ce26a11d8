"""Admission of a setpoint by the controller's own model: is it one the robot can be driven to?

The trajectory node checks its whole path before it publishes (``ButterflyTrajectory.check_path``),
but the controller cannot trust every message on ``setpoint`` (a stray publisher, a different
trajectory): non-finite, unreachable and singular setpoints are refused, counted and logged, and
the controller holds the last good one. ``setpoint_rejection`` is the test, on
the controller's model (its parameters may differ from the plant's):

* every entry of pose, velocity and acceleration (3,) each finite;
* the pose reachable (inverse kinematics in the configured working modes) and not a type-1
  singularity: ``Rrr3Model.control_terms`` (one compiled call, ~6 us here) raises otherwise;
* the smaller normalised singularity margin (type 1, type 2) at the pose >= ``min_margin``.

Pure Python and numpy: no ROS.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rrr3_model.errors import ModelError, SingularityError, UnreachablePoseError

__all__ = ["setpoint_rejection"]


def setpoint_rejection(model: Any, setpoint: Any, min_margin: float) -> str | None:
    """None when ``setpoint`` (pose [m, m, rad], velocity, acceleration: each (3,)) is usable on
    ``model`` (an rrr3_model.model.Rrr3Model) with a singularity margin >= ``min_margin`` [-];
    otherwise the reason, one short clause ('non-finite ...', 'unreachable ...', 'singular ...',
    'singularity margin ... below ...')."""
    try:
        pose = np.asarray(setpoint.pose, dtype=float)
        vel = np.asarray(setpoint.velocity, dtype=float)
        acc = np.asarray(setpoint.acceleration, dtype=float)
    except (AttributeError, TypeError, ValueError) as exc:
        return f"malformed setpoint: {exc}"
    for name, a in (("pose", pose), ("velocity", vel), ("acceleration", acc)):
        if a.shape != (3,):
            return f"malformed setpoint: {name} has shape {a.shape}, not (3,)"
        if not (math.isfinite(a[0]) and math.isfinite(a[1]) and math.isfinite(a[2])):
            return f"non-finite {name} {a.tolist()}"
    try:
        terms = model.control_terms(pose, pose_dot=vel)
    except UnreachablePoseError:
        return f"unreachable pose {pose.tolist()} for the controller's model"
    except SingularityError:
        return f"singular pose {pose.tolist()} (type 1, J not invertible)"
    except (ModelError, ValueError, np.linalg.LinAlgError) as exc:
        return f"pose {pose.tolist()} refused by the controller's model: {exc}"
    margin = float(min(terms.margins[0], terms.margins[1]))
    if not margin >= min_margin:
        return (f"singularity margin {margin:.4g} below setpoint_min_margin {min_margin:.4g} "
                f"at pose {pose.tolist()}")
    return None
