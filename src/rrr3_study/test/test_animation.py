"""rrr3_study.animation: frames, error magnification and the GIF it writes."""
from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from rrr3_model.params import load_robot_params
from rrr3_study.animation import error_gain_for, frame_indices, render_animation
from rrr3_study.errors import ReportError

PARAMS = load_robot_params()


def _run(duration=1.0, dt=1e-3, err=1e-4):
    h = np.asarray(PARAMS.home_pose)
    t = np.arange(int(round(duration / dt)) + 1) * dt
    des = np.column_stack([h[0] + 0.1 * np.cos(0.4 * np.pi * t),
                           h[1] + 0.1 * np.sin(0.8 * np.pi * t),
                           np.full_like(t, h[2])])
    act = des + np.column_stack([err * np.sin(3 * t), err * np.cos(2 * t), 0 * t])
    return t, des, act


def test_frame_indices_cover_the_run_at_the_frame_rate():
    t = np.arange(5001) * 1e-3
    idx = frame_indices(t, fps=20, speed=1.0)
    assert idx[0] == 0 and idx[-1] == 5000 and len(idx) == 101
    assert np.all(np.diff(idx) == 50)
    assert len(frame_indices(t, fps=20, speed=2.0)) == 51
    assert frame_indices(np.array([0.3]), 20).tolist() == [0]
    with pytest.raises(ReportError):
        frame_indices(t, fps=0)


def test_error_gain_is_a_round_number_that_makes_the_error_visible():
    assert error_gain_for(np.array([[1e-4, 0.0]])) == 500.0
    assert error_gain_for(np.array([[0.99e-3, 0.0]])) == 50.0
    assert error_gain_for(np.array([[3e-3, 0.0]])) == 10.0      # 16.7 -> 10
    assert error_gain_for(np.array([[3e-6, 4e-6]])) == 1e4      # |e| = 5 um -> 5 cm drawn
    assert error_gain_for(np.array([[0.2, 0.0]])) == 1.0
    assert error_gain_for(np.zeros((3, 2))) == 1.0


def test_gif_has_one_frame_per_period_and_is_small(tmp_path):
    from PIL import Image

    t, des, act = _run(1.0)
    out = render_animation(t, des, act, tmp_path / "run.gif", PARAMS, fps=10, title="test")
    assert out.is_file() and out.stat().st_size < 2_000_000
    with Image.open(out) as im:
        assert getattr(im, "n_frames", 1) == 11  # a GIF has frames
        assert im.size == (360, 468)
        first = np.asarray(im.convert("RGB")).copy()
        im.seek(10)
        last = np.asarray(im.convert("RGB"))
    assert np.any(first != last)          # the mechanism moved


def test_bad_input_and_unknown_format_are_refused(tmp_path):
    t, des, act = _run(0.1)
    with pytest.raises(ReportError, match="unknown format"):
        render_animation(t, des, act, tmp_path / "run.avi")
    with pytest.raises(ReportError, match=r"\(N, 3\)"):
        render_animation(t, des[:-1], act, tmp_path / "run.gif")
    bad = act.copy()
    bad[3, 0] = np.nan
    with pytest.raises(ReportError, match="NaN"):
        render_animation(t, des, bad, tmp_path / "run.gif")


def test_mp4_needs_the_imageio_ffmpeg_wheel(tmp_path):
    t, des, act = _run(0.2)
    if importlib.util.find_spec("imageio_ffmpeg") is None:
        with pytest.raises(ReportError, match="imageio-ffmpeg"):
            render_animation(t, des, act, tmp_path / "run.mp4")
    else:
        out = render_animation(t, des, act, tmp_path / "run.mp4", fps=10)
        assert out.stat().st_size > 1000 and out.read_bytes()[4:8] == b"ftyp"
