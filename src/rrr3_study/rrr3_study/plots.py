"""Figures in the manner of the paper's (matplotlib, Agg, PNG), for one run or several overlaid.

    path_figure        desired vs actual path in the plane (Figs. 10, 12, 13) [mm], the actual
                       path coloured by the error (one run), and beside it the error magnified
                       (desired + M (actual - desired), M a 1-2-5 number) so that a 1 mm error
                       on a 200 mm path is visible
    torque_figure      joint torques over time, one panel per joint (Figs. 11, 14) [N m]
    disturbance_figure applied disturbance vs the AFC estimate tau_d* (Fig. 15) [N m]
    error_figure       position-error norm [mm] and orientation error [mrad] over time
    run_figures        the set a report or a comparison writes: path, torques, error and, when
                       a run has a disturbance or an AFC estimate, disturbance

Each takes ``runs``: a mapping label -> bag_io.RunData (one entry for a single run) and the PNG
path to write; it returns the path. Titles, axis units and legends on every figure; legends sit
outside the axes (above them), so they never cover data. Every time plot marks each run's
controller mode switches (RunData.segments) with a vertical line and the new mode's name, and
breaks its lines where samples are missing (never a straight line across a gap).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from rrr3_control.registry import is_afc_mode

from .metrics import position_error_norm, wrap_angle  # noqa: E402
from .run_data import RunData  # noqa: E402

__all__ = [
    "path_figure",
    "torque_figure",
    "disturbance_figure",
    "error_figure",
    "error_magnification",
    "run_figures",
    "DPI",
]

#: Resolution of the PNGs (small files: they are committed under docs/figures/).
DPI = 90
#: The magnified error spans about this fraction of the path's extent.
MAGNIFIED_FRACTION = 0.15


def _save(fig: Any, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _broken(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) with a NaN after every gap (a step longer than 1.5 x the median), so that a time
    plot shows missing samples as a break instead of bridging them with a straight line."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape[0] < 3:
        return t, y
    dt = np.diff(t)
    cut = np.nonzero(dt > 1.5 * np.median(dt))[0] + 1
    if not cut.size:
        return t, y
    return np.insert(t, cut, np.nan), np.insert(y, cut, np.nan)


def _legend_above(ax: Any, ncol: int) -> None:
    """The legend in a row above the axes (outside the data area)."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(
            handles,
            labels,
            loc="lower left",
            bbox_to_anchor=(0.0, 1.01, 1.0, 0.1),
            mode="expand",
            ncol=max(1, min(ncol, len(handles))),
            fontsize=8,
            frameon=False,
            borderaxespad=0.0,
        )


def _legend_right(ax: Any) -> None:
    """The legend to the right of the axes (outside the data area), one entry a line."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(
            handles,
            labels,
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize=8,
            frameon=False,
            borderaxespad=0.0,
        )


def _mark_switches(axes: Any, runs: Mapping[str, RunData], label_top: bool = True) -> None:
    """A dotted vertical line at each mode switch of each run, the new mode named just above the
    top axis (outside the data area); the first mode is named at t = 0."""
    for r, (label, run) in enumerate(runs.items()):
        if len(run.segments) < 2:
            continue
        for n, (mode, i0, _i1) in enumerate(run.segments):
            t = float(run.t[i0])
            if i0 > 0:
                for ax in axes:
                    ax.axvline(t, color="0.35", ls=":", lw=1.0, zorder=0.5)
            if label_top:
                name = mode if len(runs) == 1 else f"{label}: {mode}"
                axes[0].annotate(
                    f"{name}",
                    xy=(t, 1.0),
                    xycoords=("data", "axes fraction"),
                    xytext=(0, 2 + 9 * ((n + r) % 2)),
                    textcoords="offset points",
                    fontsize=7,
                    va="bottom",
                    ha="center",
                    color="0.25",
                    annotation_clip=False,
                )


def error_magnification(runs: Mapping[str, RunData]) -> float:
    """M (a 1-2-5 number >= 1) so that M times the largest position error is about
    MAGNIFIED_FRACTION of the desired path's extent."""
    first = next(iter(runs.values()))
    extent = float(np.ptp(first.desired_pose[:, :2], axis=0).max()) if len(first.t) > 1 else 0.0
    err = max(
        float(np.max(position_error_norm(r.desired_pose, r.actual_pose))) for r in runs.values()
    )
    if err <= 0.0 or extent <= 0.0:
        return 1.0
    target = MAGNIFIED_FRACTION * extent / err
    if target <= 1.0:
        return 1.0
    exp = 10.0 ** math.floor(math.log10(target))
    return max(1.0, max(m * exp for m in (1.0, 2.0, 5.0) if m * exp <= target))


def path_figure(runs: Mapping[str, RunData], path: str | Path, title: str = "") -> Path:
    """Desired path (of the first run, and of each later run whose desired path differs) and
    each run's actual path in the x-y plane [mm]; left as recorded (one run: coloured by |e_xy|),
    right the error magnified M times about each run's own desired path."""
    fig, (ax, axm) = plt.subplots(1, 2, figsize=(11.0, 5.4), layout="constrained")
    first = next(iter(runs.values()))
    des = 1e3 * first.desired_pose[:, :2]
    mag = error_magnification(runs)
    for a in (ax, axm):
        a.plot(des[:, 0], des[:, 1], "k--", lw=1.2, label="desired", zorder=3)
    drawn = [first.desired_pose[:, :2]]
    for label, run in list(runs.items())[1:]:  # another desired path (a run of another scenario)
        own = run.desired_pose[:, :2]
        if not any(d.shape == own.shape and np.array_equal(d, own) for d in drawn):
            for a in (ax, axm):
                a.plot(1e3 * own[:, 0], 1e3 * own[:, 1], "k:", lw=1.2,
                       label=f"desired: {label}", zorder=3)
            drawn.append(own)
    if len(runs) == 1:
        run = first
        act = 1e3 * run.actual_pose[:, :2]
        err = 1e3 * position_error_norm(run.desired_pose, run.actual_pose)
        seg = np.stack([act[:-1], act[1:]], axis=1)
        lc = LineCollection(list(seg), array=err[:-1], cmap="viridis", lw=2.0, zorder=2)
        ax.add_collection(lc)
        ax.plot([], [], color=plt.get_cmap("viridis")(0.7), lw=2.0, label="actual (colour: |e_xy|)")
        fig.colorbar(lc, ax=ax, shrink=0.8, label="|e_xy| [mm]")
    else:
        for label, run in runs.items():
            ax.plot(
                1e3 * run.actual_pose[:, 0],
                1e3 * run.actual_pose[:, 1],
                lw=1.0,
                label=f"actual: {label}",
            )
    for label, run in runs.items():
        own_des = 1e3 * run.desired_pose[:, :2]
        magnified = own_des + mag * (1e3 * run.actual_pose[:, :2] - own_des)
        axm.plot(
            magnified[:, 0],
            magnified[:, 1],
            lw=1.0,
            label=f"actual, error x{mag:g}" + ("" if len(runs) == 1 else f": {label}"),
        )
    rows = math.ceil((len(drawn) + len(runs)) / 2)  # of the legends above the axes
    pad = 6 + 15 * rows  # [pt]: the title above the legend's rows (about 15 pt each)
    ax.set_title("as recorded", fontsize=9, pad=pad)
    axm.set_title(
        f"error magnified {mag:g} times: desired + {mag:g} (actual - desired)", fontsize=9, pad=pad
    )
    for a in (ax, axm):
        a.set_xlabel("x [mm]")
        a.set_ylabel("y [mm]")
        a.set_aspect("equal", adjustable="datalim")
        a.autoscale_view()
        a.grid(True, alpha=0.3)
        _legend_above(a, 2)
    fig.suptitle(title or "Platform path in the plane: desired vs actual", fontsize=10)
    return _save(fig, path)


def torque_figure(runs: Mapping[str, RunData], path: str | Path, title: str = "") -> Path:
    """Commanded torque of each active joint over time, one panel per joint [N m]."""
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 7.0), sharex=True, layout="constrained")
    for j, ax in enumerate(axes):
        for label, run in runs.items():
            ax.plot(*_broken(run.t, run.torque[:, j]), lw=0.9, label=label)
        ax.set_ylabel(f"tau_{j + 1} [N m]")
        ax.grid(True, alpha=0.3)
    _mark_switches(axes, runs)
    _legend_right(axes[0])
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title or "Actuated joint torques", fontsize=10)
    return _save(fig, path)


def disturbance_figure(
    runs: Mapping[str, RunData],
    path: str | Path,
    joint: int = 1,
    title: str = "",
    zoom_s: float = 0.4,
) -> Path:
    """Applied disturbance on ``joint`` (1-based) and each AFC run's estimate [N m]: the whole run
    above, the last ``zoom_s`` seconds below (the 50 rad/s harmonic is unreadable at full scale).
    Each distinct applied disturbance is drawn once (black, dashed for a second one)."""
    j = joint - 1
    fig, axes = plt.subplots(2, 1, figsize=(7.0, 6.5), layout="constrained")
    t_end = max(float(r.t[-1]) for r in runs.values())
    for k, ax in enumerate(axes):
        drawn: list[np.ndarray] = []
        for label, run in runs.items():
            if run.disturbance is not None and not any(
                d.shape == run.disturbance.shape and (d == run.disturbance).all() for d in drawn
            ):
                style = "k-" if not drawn else "k--"
                ax.plot(*_broken(run.t, run.disturbance[:, j]), style, lw=1.4,
                        label=f"applied: {label}")
                drawn.append(run.disturbance)
            if run.disturbance_estimate is not None and (
                run.afc or any(is_afc_mode(m) for m in run.modes)
            ):
                ax.plot(*_broken(run.t, run.disturbance_estimate[:, j]), lw=0.9,
                        label=f"AFC estimate: {label}")
        ax.set_ylabel(f"torque on joint {joint} [N m]")
        ax.grid(True, alpha=0.3)
        if k == 1:
            ax.set_xlim(max(0.0, t_end - zoom_s), t_end)
            ax.set_xlabel(f"t [s] (last {zoom_s:g} s)")
        else:
            ax.set_xlabel("t [s]")
    _mark_switches(axes[:1], runs)
    _mark_switches(axes[1:], runs, label_top=False)
    _legend_right(axes[0])
    fig.suptitle(title or f"Disturbance on joint {joint}: applied vs AFC estimate", fontsize=10)
    return _save(fig, path)


def error_figure(runs: Mapping[str, RunData], path: str | Path, title: str = "") -> Path:
    """Position-error norm [mm] and orientation error [mrad] (desired minus ground truth) over
    time."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.0, 6.0), sharex=True, layout="constrained")
    for label, run in runs.items():
        exy = 1e3 * position_error_norm(run.desired_pose, run.actual_pose)
        ephi = 1e3 * wrap_angle(run.desired_pose[:, 2] - run.actual_pose[:, 2])
        ax1.plot(*_broken(run.t, exy), lw=0.9, label=label)
        ax2.plot(*_broken(run.t, ephi), lw=0.9, label=label)
    ax1.set_ylabel("|e_xy| [mm]")
    ax2.set_ylabel("e_phi [mrad]")
    ax2.set_xlabel("t [s]")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    _mark_switches((ax1, ax2), runs)
    _legend_right(ax1)
    fig.suptitle(title or "Tracking error (desired minus actual)", fontsize=10)
    return _save(fig, path)


def _has_disturbance_plot(runs: Mapping[str, RunData]) -> bool:
    return any((r.disturbance is not None and r.disturbance_model not in ("", "none")) or r.afc
               for r in runs.values())


def run_figures(runs: Mapping[str, RunData], out: str | Path, prefix: str,
                what: str) -> list[Path]:
    """The figures of one run or of several overlaid, ``out/<prefix>{path,torques,error}.png``
    and, when a run has a disturbance (other than 'none') or is an AFC run,
    ``<prefix>disturbance.png`` (joint 1); ``what`` ends each title (the runs, in brackets).
    Returns the paths written."""
    out = Path(out)
    files = [path_figure(runs, out / f"{prefix}path.png",
                         f"Path in the plane: desired vs actual\n({what})"),
             torque_figure(runs, out / f"{prefix}torques.png",
                           f"Actuated joint torques\n({what})"),
             error_figure(runs, out / f"{prefix}error.png",
                          f"Tracking error (desired minus actual)\n({what})")]
    if _has_disturbance_plot(runs):
        files.append(disturbance_figure(runs, out / f"{prefix}disturbance.png", joint=1,
                                        title="Disturbance on joint 1: applied vs AFC "
                                              f"estimate\n({what})"))
    return files
