"""Home-pose analysis: where to centre the butterfly (Eq. 33-34) and with which working modes.

Objective for a candidate home (x_p0, y_p0, phi_0) and working modes: the minimum over the whole
path x = x_p0 + 0.1 cos(0.4 pi t), y = y_p0 + 0.1 sin(0.8 pi t), phi = phi_0, 0 <= t <= 5 s, of the
smaller of the two normalised singularity margins (``closed_form.margin_terms``: type 1 = min |sin|
of the elbow angles, type 2 = inverse condition number of the homogenised A); -1 if any path point
is unreachable.  Search: a grid over (x_p0, y_p0, phi_0) for each of the 8 working-mode sign
combinations, then Nelder-Mead refinement of the best grid points (``n_fine`` path points), the
refined candidates compared on ``n_check`` path points, and each mode's winner re-checked on
``n_verify`` path points (the margins reported in ``HomeCandidate``).

Run ``python -m rrr3_model.workspace`` to print the analysis (docs/home-pose.md holds its result).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import minimize

from . import closed_form as cf
from .jit import njit
from .params import RobotParams, load_robot_params

__all__ = ["butterfly_path", "path_min_margin", "path_margins", "HomeCandidate",
           "search_home_pose", "mode_name", "main"]

PATH_DURATION = 5.0      # s (Eq. 33-34: 0 <= t <= 5 s)
PATH_AMPLITUDE = 0.1     # m


def butterfly_path(home: Sequence[float] | np.ndarray, t: ArrayLike) -> np.ndarray:
    """Poses (n, 3) of the butterfly about home (3,) at times t (n,) [s] (Eq. 33-34, phi fixed)."""
    t = np.asarray(t, dtype=float)
    return np.column_stack([home[0] + PATH_AMPLITUDE * np.cos(0.4 * np.pi * t),
                            home[1] + PATH_AMPLITUDE * np.sin(0.8 * np.pi * t),
                            np.full(t.shape, float(home[2]))])


@njit
def path_min_margin(x0: float, y0: float, phi0: float, p: np.ndarray,
                    n: int) -> tuple[float, float]:
    """(min type-1 margin, min type-2 margin) over n path samples; (-1, -1) if unreachable."""
    out = np.empty(2)
    m1 = 1.0
    m2 = 1.0
    for k in range(n):
        t = PATH_DURATION * k / (n - 1)
        x = x0 + PATH_AMPLITUDE * math.cos(0.4 * math.pi * t)
        y = y0 + PATH_AMPLITUDE * math.sin(0.8 * math.pi * t)
        if cf.margin_terms(x, y, phi0, p, out) != cf.OK:
            return -1.0, -1.0
        m1 = min(m1, out[0])
        m2 = min(m2, out[1])
    return m1, m2


def path_margins(params: RobotParams, home: Sequence[float] | np.ndarray,
                 n: int = 2001) -> np.ndarray:
    """(n, 2) margins [type 1, type 2] along the butterfly about home (numpy kinematics)."""
    from .kinematics import singularity_margins
    return np.array([singularity_margins(params, x)
                     for x in butterfly_path(home, np.linspace(0.0, PATH_DURATION, n))])


def mode_name(modes: Any) -> str:
    """'+-+' style name of working modes (the sign of psi_i in A.1 per leg)."""
    return "".join("+" if m > 0 else "-" for m in modes)


@dataclass(frozen=True)
class HomeCandidate:
    """Best home pose found for one working-mode combination."""

    working_modes: tuple
    home_pose: tuple
    min_margin: float          # min over the path of min(type 1, type 2)
    type1: float               # min over the path of the type-1 margin
    type2: float               # min over the path of the type-2 margin

    @property
    def name(self) -> str:
        return mode_name(self.working_modes)


def _objective(p: np.ndarray, home: Any, n: int) -> float:
    m1, m2 = path_min_margin(home[0], home[1], home[2], p, n)
    return min(m1, m2)


def search_home_pose(params: RobotParams | None = None, grid_step: float = 0.025,
                     phi_step_deg: float = 5.0, n_coarse: int = 51, n_fine: int = 201,
                     n_check: int = 2001, refine: int = 3,
                     n_verify: int = 20001) -> list[HomeCandidate]:
    """Best home pose per working-mode combination (8 entries, best first).

    grid_step [m], phi_step_deg [deg]: the grid; n_coarse, n_fine, n_check, n_verify: path samples
    of the grid scores, the Nelder-Mead objective, the comparison of the ``refine`` refined grid
    points, and the final re-check of each mode's winner (whose margins the candidate reports).
    """
    params = load_robot_params() if params is None else params
    xs = np.arange(0.15, 0.85 + 1e-9, grid_step)
    ys = np.arange(0.05, 0.75 + 1e-9, grid_step)
    phis = np.deg2rad(np.arange(-180.0, 180.0, phi_step_deg))
    results = []
    for modes in itertools.product((1, -1), repeat=3):
        p = cf.pack_params(params.replace(working_modes=modes))
        scores = np.full((xs.size, ys.size, phis.size), -1.0)
        for i, x in enumerate(xs):
            for j, y in enumerate(ys):
                for k, ph in enumerate(phis):
                    scores[i, j, k] = _objective(p, (x, y, ph), n_coarse)
        best_idx = np.argsort(scores.ravel())[::-1][:refine]
        best = None
        for flat in best_idx:
            i, j, k = np.unravel_index(flat, scores.shape)
            if scores[i, j, k] <= 0:
                continue
            x0 = np.array([xs[i], ys[j], phis[k]])
            res = minimize(lambda h, p=p: -_objective(p, h, n_fine), x0, method="Nelder-Mead",
                           options=dict(xatol=1e-4, fatol=1e-6, maxiter=400,
                                        initial_simplex=x0 + np.vstack(
                                            [np.zeros(3), np.diag([0.02, 0.02, 0.05])])))
            h = res.x if -res.fun >= scores[i, j, k] else x0
            m1, m2 = path_min_margin(h[0], h[1], h[2], p, n_check)
            cand = HomeCandidate(tuple(modes), tuple(float(v) for v in h), min(m1, m2), m1, m2)
            if best is None or cand.min_margin > best.min_margin:
                best = cand
        if best is None:
            best = HomeCandidate(tuple(modes), (math.nan,) * 3, -1.0, -1.0, -1.0)
        else:
            m1, m2 = path_min_margin(*best.home_pose, p, n_verify)
            best = HomeCandidate(best.working_modes, best.home_pose, min(m1, m2), m1, m2)
        results.append(best)
    return sorted(results, key=lambda c: -c.min_margin)


def main() -> None:  # pragma: no cover - a report script
    """Print the home-pose analysis (docs/home-pose.md): python -m rrr3_model.workspace."""
    import time

    t0 = time.perf_counter()
    res = search_home_pose()
    print(f"home-pose search: {time.perf_counter() - t0:.1f} s")
    print("| modes | x_p0 [m] | y_p0 [m] | phi_0 [deg] | min margin | type 1 | type 2 |")
    print("|---|---|---|---|---|---|---|")
    for c in res:
        x, y, ph = c.home_pose
        print(
            f"| {c.name} | {x:.4f} | {y:.4f} | {math.degrees(ph):.2f} | {c.min_margin:.4f} | "
            f"{c.type1:.4f} | {c.type2:.4f} |"
        )


if __name__ == "__main__":  # pragma: no cover
    main()
