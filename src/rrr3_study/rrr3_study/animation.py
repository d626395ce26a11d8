"""The recorded run as a moving picture: the mechanism, desired vs actual path, a time cursor.

``render_animation(t, desired_pose, actual_pose, path)`` draws, per frame, the base triangle and
motors, the active and passive links, the platform triangle (all from ``rrr3_model.geometry``, the
kinematics' own points, so the picture is the robot the markers show), the whole desired path, the
actual path so far, the tracking error as a vector from the desired to the actual position
magnified ``error_gain`` times and labelled with its true size, and below, the position error
|e| [mm] over time with a cursor at the frame's time. The arrays are those ``bag_io.read_run``
gives (``RunData.t``, ``desired_pose``, ``actual_pose``), so any bag of the cell animates.

Writers: '.gif' with matplotlib's PillowWriter (Pillow comes with matplotlib); '.mp4' with
matplotlib's FFMpegWriter on the ffmpeg binary the ``imageio-ffmpeg`` wheel ships (a registry
package, no system ffmpeg); without that package an MP4 is refused with ``ReportError``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from rrr3_model.geometry import mechanism_geometry_series
from rrr3_model.params import RobotParams, load_robot_params

from .errors import ReportError

__all__ = ["render_animation", "frame_indices", "error_gain_for", "WRITERS"]

#: file suffix -> writer name
WRITERS = {".gif": "pillow", ".mp4": "ffmpeg"}
#: the magnified error vector is drawn at most this long [m] (error_gain_for)
_ERROR_DRAWN_M = 0.05


def frame_indices(t: np.ndarray, fps: float, speed: float = 1.0) -> np.ndarray:
    """Sample indices (M,) into the sorted times t (N,) [s] for frames every speed/fps seconds of
    simulation from t[0] (the last sample always included), no index twice."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ReportError("animation: need at least one sample")
    if not (fps > 0 and speed > 0):
        raise ReportError(f"animation: fps and speed must be positive, got {fps}, {speed}")
    n = int(math.floor((t[-1] - t[0]) * fps / speed + 1e-9)) + 1
    times = t[0] + np.arange(n) * speed / fps
    idx = np.clip(np.searchsorted(t, times - 1e-12), 0, t.size - 1)
    idx = np.unique(np.append(idx, t.size - 1))
    return idx


def error_gain_for(position_error: np.ndarray) -> float:
    """The largest of 1, 2, 5 x 10^k (>= 1) that draws the largest position error (N, 2) [m] at
    most ~5 cm long."""
    e = float(np.max(np.linalg.norm(np.asarray(position_error, dtype=float).reshape(-1, 2), axis=1),
                     initial=0.0))
    if not e > 0 or not math.isfinite(e):
        return 1.0
    room = _ERROR_DRAWN_M / e
    if room < 1.0:
        return 1.0
    k = math.floor(math.log10(room))
    return float(max(m * 10.0 ** k for m in (1, 2, 5) if m * 10.0 ** k <= room * (1 + 1e-12)))


def _writer(path: Path, fps: int) -> Any:
    import matplotlib.animation as manim

    kind = WRITERS.get(path.suffix.lower())
    if kind is None:
        raise ReportError(f"animation: {path.name}: unknown format, use one of {sorted(WRITERS)}")
    if kind == "pillow":
        return manim.PillowWriter(fps=fps)
    try:
        import imageio_ffmpeg
    except ImportError as exc:
        raise ReportError("animation: an MP4 needs the ffmpeg binary of the imageio-ffmpeg wheel "
                          "(PyPI), which is not installed; write a .gif instead") from exc
    import matplotlib

    matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    return manim.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])


def render_animation(t: Any, desired_pose: Any, actual_pose: Any, path: str | Path,
                     params: RobotParams | None = None, *, fps: int = 20, speed: float = 1.0,
                     error_gain: float | None = None, title: str = "", dpi: int = 72,
                     size_in: float = 5.0) -> Path:
    """Write the animation of one run to ``path`` ('.gif' or '.mp4'); returns the path.

    t (N,) [s] sorted; desired_pose, actual_pose (N, 3) [m, m, rad]; params: the robot (default
    packaged robot.yaml); fps: frames per second of the file; speed: simulation seconds per
    second of the file; error_gain: magnification of the drawn error vector (default
    ``error_gain_for`` the run); dpi and size_in [inch]: the picture size (5 in at 72 dpi = 360 px
    wide). The mechanism is drawn at the actual pose (the robot), with theta from the inverse
    kinematics. Raises ReportError for bad input or an unavailable writer.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(t, dtype=float)
    des = np.asarray(desired_pose, dtype=float)
    act = np.asarray(actual_pose, dtype=float)
    if des.shape != act.shape or des.shape != (t.size, 3):
        raise ReportError(f"animation: need t (N,), desired and actual poses (N, 3); got "
                          f"{t.shape}, {des.shape}, {act.shape}")
    if t.size and not (np.all(np.isfinite(des)) and np.all(np.isfinite(act))):
        raise ReportError("animation: the poses hold NaN or inf")
    path = Path(path)
    if int(fps) != fps or fps < 1:
        raise ReportError(f"animation: fps must be a positive whole number, got {fps}")
    writer = _writer(path, int(fps))
    params = load_robot_params() if params is None else params
    idx = frame_indices(t, fps, speed)
    geo = mechanism_geometry_series(params, act[idx])
    err = act[:, :2] - des[:, :2]
    gain = error_gain_for(err) if error_gain is None else float(error_gain)
    err_mm = 1e3 * np.linalg.norm(err, axis=1)

    fig = plt.figure(figsize=(size_in, size_in * 1.3), dpi=dpi)
    ax = fig.add_axes((0.12, 0.34, 0.83, 0.6))
    ax_e = fig.add_axes((0.14, 0.07, 0.81, 0.15))
    o = params.base_positions
    ax.plot(*np.vstack([o, o[:1]]).T, color="0.45", lw=2)
    ax.plot(o[:, 0], o[:, 1], "s", color="0.15", ms=8)
    ax.plot(des[:, 0], des[:, 1], "--", color="k", lw=0.8, alpha=0.6, label="desired path")
    (trail,) = ax.plot([], [], color="tab:red", lw=1.2, label="actual path")
    act_links = [ax.plot([], [], color="tab:blue", lw=3)[0] for _ in range(3)]
    pas_links = [ax.plot([], [], color="tab:orange", lw=2)[0] for _ in range(3)]
    (joints,) = ax.plot([], [], "o", color="0.3", ms=4)
    (platform,) = ax.plot([], [], color="tab:green", lw=2)
    (err_line,) = ax.plot([], [], color="m", lw=2, label=f"error x{gain:g}")
    err_text = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=8,
                       bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})
    ax.set_aspect("equal")
    allx = np.concatenate([o[:, 0], geo.elbows[..., 0].ravel(),
                           geo.platform_joints[..., 0].ravel(), des[:, 0]])
    ally = np.concatenate([o[:, 1], geo.elbows[..., 1].ravel(),
                           geo.platform_joints[..., 1].ravel(), des[:, 1]])
    pad = 0.05
    ax.set_xlim(allx.min() - pad, allx.max() + pad)
    ax.set_ylim(ally.min() - pad, ally.max() + pad)
    ax.set_xlabel("x [m]", fontsize=8)
    ax.set_ylabel("y [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=3, fontsize=7, frameon=False)
    ax.set_title(title or "3-RRR: desired vs actual", fontsize=9)
    ax_e.plot(t, err_mm, color="tab:red", lw=0.8)
    cursor = ax_e.axvline(t[0], color="k", lw=1)
    ax_e.set_xlim(t[0], max(t[-1], t[0] + 1e-9))
    ax_e.set_xlabel("t [s]", fontsize=8)
    ax_e.set_ylabel("|e| [mm]", fontsize=8)
    ax_e.tick_params(labelsize=7)

    try:
        with writer.saving(fig, str(path), dpi):
            for f, k in enumerate(idx):
                for i in range(3):
                    act_links[i].set_data([o[i, 0], geo.elbows[f, i, 0]],
                                          [o[i, 1], geo.elbows[f, i, 1]])
                    pas_links[i].set_data([geo.elbows[f, i, 0], geo.platform_joints[f, i, 0]],
                                          [geo.elbows[f, i, 1], geo.platform_joints[f, i, 1]])
                pj = geo.platform_joints[f]
                joints.set_data(np.r_[geo.elbows[f, :, 0], pj[:, 0]],
                                np.r_[geo.elbows[f, :, 1], pj[:, 1]])
                platform.set_data(np.r_[pj[:, 0], pj[0, 0]], np.r_[pj[:, 1], pj[0, 1]])
                trail.set_data(act[: k + 1, 0], act[: k + 1, 1])
                tip = des[k, :2] + gain * err[k]
                err_line.set_data([des[k, 0], tip[0]], [des[k, 1], tip[1]])
                err_text.set_text(f"t = {t[k]:.2f} s   |e| = {err_mm[k]:.3f} mm "
                                  f"(drawn x{gain:g})")
                cursor.set_xdata([t[k], t[k]])
                writer.grab_frame()
    except (OSError, ValueError, RuntimeError) as exc:
        raise ReportError(f"animation: cannot write {path}: {exc}") from exc
    finally:
        plt.close(fig)
    return path
