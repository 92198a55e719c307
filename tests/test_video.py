"""eval/video.py: a tiny headless render of a synthetic episode to GIF, and its clear errors.

No MJX compile: the trajectory is synthetic. The GL context is opened by eval.video itself (EGL,
else OSMesa), so this works under CI's MUJOCO_GL=disable; it skips only where neither backend works.
"""
from __future__ import annotations

import importlib
import os

import numpy as np
import pytest

from eval import video


def _episode(steps: int = 12) -> np.ndarray:
    """One agent circling east of one target moving north: positions [S, 2, 3]."""
    s = np.arange(steps, dtype=float)
    agent = np.stack([60 + 30 * np.cos(0.4 * s), 30 * np.sin(0.4 * s), np.full(steps, -8.0)], -1)
    target = np.stack([np.zeros(steps), 10.0 * s, np.full(steps, -12.0)], -1)
    return np.stack([agent, target], axis=1)


def _render_or_skip(*args, **kwargs):
    try:
        return video.render_frames(*args, **kwargs)
    except video.VideoError as e:
        if "no headless GL backend" in str(e):
            pytest.skip(f"no headless GL backend (EGL or OSMesa) works in this container: {e}")
        raise


def test_gif_has_the_frames_and_shows_the_vehicles(tmp_path):
    frames, backend = _render_or_skip(_episode(), 1, frames=6, size=(96, 72), step_s=30.0)
    assert backend in video.GL_BACKENDS
    path = tmp_path / "episode.gif"
    video.write_video(path, frames, fps=10)
    assert path.exists() and not [p for p in os.listdir(tmp_path) if p != "episode.gif"]  # no temp left

    import imageio.v3 as iio
    read = iio.imread(path, index=None)
    assert read.shape == (6, 72, 96, 3)
    assert np.abs(read[1:].astype(int) - read[:-1].astype(int)).sum(axis=(1, 2, 3)).min() > 0  # it moves
    # The agent (blue) and the target (red) are on screen in every frame.
    r, g, b = (read[..., i].astype(int) for i in range(3))
    blue = ((b > 170) & (r < 120)).sum(axis=(1, 2))
    red = ((r > 170) & (g < 120) & (b < 120)).sum(axis=(1, 2))
    assert (blue > 0).all() and (red > 0).all(), (blue, red)


def test_interpolation_passes_the_steps_and_heads_along_the_path():
    pos = _episode()
    at, heading = video.interpolate(pos, np.arange(len(pos), dtype=float))
    np.testing.assert_allclose(at, pos, atol=1e-9)
    np.testing.assert_allclose(heading[3:-3, 1], np.pi / 2, atol=1e-6)  # the target goes north


def test_bad_extension_is_refused_before_any_work(tmp_path):
    with pytest.raises(video.VideoError, match=r"unknown video extension '\.avi'.*\.gif, \.mp4"):
        video.render_episode(tmp_path / "x.avi", _episode(), 1)
    with pytest.raises(video.VideoError, match="unknown video extension"):
        video.check_path(tmp_path / "noext")
    from eval import gazebo_like
    with pytest.raises(SystemExit) as e:  # argparse error, before the evaluation starts
        gazebo_like.main(["--config", "1v1slow", "--video", str(tmp_path / "x.webm")])
    assert e.value.code == 2
    assert not list(tmp_path.iterdir())


def test_mp4_round_trip(tmp_path):
    """imageio-ffmpeg is a dependency (pyproject), so .mp4 works on a fresh install."""
    frames, _ = _render_or_skip(_episode(), 1, frames=4, size=(96, 80), step_s=30.0)
    path = tmp_path / "episode.mp4"  # sizes divisible by 16, as the default 320x240, for H.264
    video.write_video(path, frames, fps=10)
    import imageio.v3 as iio
    read = iio.imread(path, index=None, plugin="FFMPEG")
    assert read.shape[0] == 4 and read.shape[1:3] == (80, 96)


def test_mp4_without_ffmpeg_says_what_to_install(tmp_path, monkeypatch):
    real_import = importlib.import_module

    def no_ffmpeg(name, *args):
        if name == "imageio_ffmpeg":
            raise ImportError(name)
        return real_import(name, *args)

    monkeypatch.setattr(importlib, "import_module", no_ffmpeg)
    with pytest.raises(video.VideoError, match="pip install imageio-ffmpeg.*gif"):
        video.check_path(tmp_path / "x.mp4")


@pytest.mark.parametrize("egl_works", [True, False])
def test_a_failing_mujoco_gl_choice_says_what_was_tried(monkeypatch, egl_works):
    """MUJOCO_GL=osmesa without libOSMesa: the message says so and, where EGL works, to use it."""
    import ctypes.util
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    monkeypatch.setattr(ctypes.util, "find_library", lambda name: None)
    monkeypatch.setattr(video, "_probe", lambda name: None if egl_works and name == "egl" else "no display")
    with pytest.raises(video.VideoError) as e:
        video.open_gl_context(8, 8)
    message = str(e.value)
    assert "osmesa: libOSMesa not found" in message
    if egl_works:
        assert "MUJOCO_GL=osmesa does not work here" in message and "set MUJOCO_GL=egl" in message
    else:
        assert "tried osmesa (MUJOCO_GL), then egl" in message
