"""Figures of a sweep (rrr3_study.sweep): a heatmap over two swept keys, curves over one.

Figure entries of a spec:

    {kind: heatmap, x: <key>, y: <key>, value: <metric column>, log_x: bool, log_y: bool,
     bound: tde, file: <name>.png}
    {kind: curve, x: <key>, value: <metric column>, by: <key>, log_x: bool, log_y: bool, file: ...}

Diverged runs are drawn as such (a hatched cell marked 'div' on a heatmap, an 'x' on the top edge
of a curve plot), never as numbers. ``bound: tde`` draws the time-delay-estimation stability bound
IN < 2 min lambda(M) along the scenario's path (rrr3_control.afc.tde_inertia_bound) as a line at
that y (the heatmap's y must then be the AFC inertia).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rrr3_control.afc import tde_inertia_bound  # noqa: E402

from .errors import SweepError  # noqa: E402
from .scenario import make_scenario, plant_robot, scenario_trajectory  # noqa: E402

__all__ = ["path_tde_bound", "sweep_figures"]

#: Metric columns in mm / mrad on the figures (the rows hold SI units).
_SCALE = {
    "rms_pos_err_m": (1e3, "RMS position error [mm]"),
    "max_pos_err_m": (1e3, "max position error [mm]"),
    "rms_phi_err_rad": (1e3, "RMS orientation error [mrad]"),
}


def path_tde_bound(scenario_fields: Mapping[str, Any], samples: int = 201) -> float:
    """2 min lambda(M) [kg m^2] over ``samples`` poses of the scenario's path, M the joint-space
    inertia of the plant's robot (rrr3_control.afc.tde_inertia_bound)."""
    from rrr3_model.model import Rrr3Model

    sc = make_scenario(**dict(scenario_fields))
    model = Rrr3Model(plant_robot(sc))
    traj = scenario_trajectory(sc)
    times = np.linspace(0.0, traj.duration, samples)
    mass = [model.control_terms(traj.setpoint(t).pose, pose_dot=np.zeros(3)).mass for t in times]
    return tde_inertia_bound(np.array(mass))


def _numeric(values: Any) -> np.ndarray:
    out = []
    for v in values:
        if isinstance(v, str):
            v = json.loads(v)
        out.append(float(np.mean(v)) if isinstance(v, list) else float(v))
    return np.array(out)


def _label(key: str) -> str:
    return _SCALE.get(key, (1.0, key))[1]


def _heatmap(df: Any, fig_spec: Mapping[str, Any], spec: Any, path: Path) -> None:
    x, y, value = fig_spec["x"], fig_spec["y"], fig_spec.get("value", "rms_pos_err_m")
    scale = _SCALE.get(value, (1.0, value))[0]
    xs, ys = _numeric(df[x]), _numeric(df[y])
    ux, uy = np.unique(xs), np.unique(ys)
    grid = np.full((len(uy), len(ux)), np.nan)
    div = np.zeros_like(grid, dtype=bool)
    for xv, yv, val, d in zip(xs, ys, df[value], df["diverged"], strict=True):
        i, j = np.searchsorted(uy, yv), np.searchsorted(ux, xv)
        if bool(d):
            div[i, j] = True
        elif val is not None and np.isfinite(val):
            grid[i, j] = scale * float(val)
    fig, ax = plt.subplots(figsize=(7.0, 4.8))
    cx = np.log10(ux) if fig_spec.get("log_x") else ux
    cy = np.log10(uy) if fig_spec.get("log_y") else uy

    def edges(c: np.ndarray) -> np.ndarray:
        if len(c) == 1:
            return np.array([c[0] - 0.5, c[0] + 0.5])
        mid = 0.5 * (c[1:] + c[:-1])
        return np.concatenate([[2 * c[0] - mid[0]], mid, [2 * c[-1] - mid[-1]]])

    ex, ey = edges(cx), edges(cy)
    mesh = ax.pcolormesh(
        ex,
        ey,
        np.ma.masked_invalid(grid),
        cmap="viridis",
        shading="flat",
        norm=matplotlib.colors.LogNorm() if np.nanmin(grid, initial=np.inf) > 0 else None,
    )
    fig.colorbar(mesh, ax=ax, label=_label(value))
    for i in range(len(uy)):
        for j in range(len(ux)):
            if div[i, j]:
                ax.add_patch(
                    matplotlib.patches.Rectangle(
                        (ex[j], ey[i]),
                        ex[j + 1] - ex[j],
                        ey[i + 1] - ey[i],
                        facecolor="0.85",
                        hatch="//",
                        edgecolor="0.4",
                    )
                )
                ax.text(cx[j], cy[i], "div", ha="center", va="center", fontsize=8)
    if fig_spec.get("bound") == "tde":
        b = path_tde_bound(spec.base)
        yb = np.log10(b) if fig_spec.get("log_y") else b
        ax.axhline(yb, color="red", lw=2)
        ax.text(
            ex[0], yb, f" TDE bound IN < 2 min eig(M) = {b:.3f} kg m^2", color="red", va="bottom"
        )
    ax.set_xlabel(("log10 " if fig_spec.get("log_x") else "") + x)
    ax.set_ylabel(("log10 " if fig_spec.get("log_y") else "") + y)
    ax.set_title(f"{spec.name}: {_label(value)}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _curve(df: Any, fig_spec: Mapping[str, Any], spec: Any, path: Path) -> None:
    x, value, by = fig_spec["x"], fig_spec.get("value", "rms_pos_err_m"), fig_spec.get("by")
    scale = _SCALE.get(value, (1.0, value))[0]
    fig, ax = plt.subplots(figsize=(7.0, 4.5))
    groups = [(None, df)] if not by else list(df.groupby(by, sort=False))
    for name, g in groups:
        xs = _numeric(g[x])
        order = np.argsort(xs)
        vals = np.array(
            [
                np.nan if (d or v is None) else scale * float(v)
                for v, d in zip(g[value], g["diverged"], strict=True)
            ]
        )
        (line,) = ax.plot(
            xs[order], vals[order], "o-", label=str(name) if name is not None else value
        )
        dv = np.array([bool(d) for d in g["diverged"]])
        if dv.any():
            ax.scatter(
                xs[dv],
                np.full(dv.sum(), 1.0),
                marker="x",
                color=line.get_color(),
                transform=ax.get_xaxis_transform(),
                clip_on=False,
                label=f"{name}: diverged",
            )
    if fig_spec.get("log_x"):
        xs_all = _numeric(df[x])
        if np.any(xs_all <= 0):  # a zero baseline: linear up to the smallest positive value
            ax.set_xscale("symlog", linthresh=float(np.min(xs_all[xs_all > 0])))
        else:
            ax.set_xscale("log")
    if fig_spec.get("log_y"):
        ax.set_yscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(_label(value))
    ax.set_title(spec.name)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def sweep_figures(df: Any, spec: Any, folder: Path) -> list[Path]:
    """The figures of ``spec.figures`` from the rows ``df`` into ``folder``; returns their paths."""
    paths = []
    for i, f in enumerate(spec.figures):
        kind = f.get("kind")
        if kind not in ("heatmap", "curve") or "x" not in f or (kind == "heatmap" and "y" not in f):
            raise SweepError(
                f"sweep {spec.name!r}: figure {i}: needs kind heatmap (x, y) or curve (x), "
                f"got {dict(f)}"
            )
        for key in (
            [f["x"]] + ([f["y"]] if kind == "heatmap" else []) + ([f["by"]] if f.get("by") else [])
        ):
            if key not in df.columns:
                raise SweepError(
                    f"sweep {spec.name!r}: figure {i}: {key!r} is not a swept key "
                    f"({list(df.columns)})"
                )
        path = Path(folder) / f.get("file", f"{spec.name}_{kind}_{i}.png")
        (_heatmap if kind == "heatmap" else _curve)(df, f, spec, path)
        paths.append(path)
    return paths
