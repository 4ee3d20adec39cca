"""Videos (MP4 through imageio-ffmpeg, GIF) and the headless OpenGL choice."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.files import OutputPathError
from baselines.video import (
    RenderingUnavailableError,
    ensure_headless_gl,
    save_video,
    select_gl_backend,
)


def _frames(count: int = 6, height: int = 33, width: int = 48) -> list[np.ndarray]:
    """Frames of distinct flat grey levels (odd height: H.264 needs even sizes)."""
    return [np.full((height, width, 3), 40 * i, dtype=np.uint8) for i in range(count)]


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_video_holds_every_frame(tmp_path, suffix):
    """Read back with an independent decoder: as many frames as written, of the written size
    (MP4 cropped to even sizes), grey levels kept to the codec's quantization (a few levels)."""
    import imageio.v3 as iio

    frames = _frames()
    path = save_video(frames, tmp_path / f"run{suffix}")
    assert path == tmp_path / f"run{suffix}"
    read = iio.imread(path, index=None)
    assert read.shape[0] == len(frames)
    height = 32 if suffix == ".mp4" else 33
    assert read.shape[1:3] == (height, 48)
    levels = read[..., :3].reshape(len(frames), -1).mean(axis=1)
    np.testing.assert_allclose(levels, [f.mean() for f in frames], atol=4.0)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary file left


def test_video_path_and_frames_are_checked(tmp_path):
    with pytest.raises(OutputPathError, match="must end in .mp4 or .gif"):
        save_video(_frames(), tmp_path / "run.avi")
    with pytest.raises(ValueError, match="no frames"):
        save_video([], tmp_path / "run.mp4")


def test_headless_gl_is_chosen_where_there_is_no_display(monkeypatch):
    """No MUJOCO_GL and no display: EGL where libEGL is found (and MUJOCO_GL set for MuJoCo),
    else a named error saying what to install."""
    import ctypes.util

    for name in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(ctypes.util, "find_library", lambda name: "libEGL.so.1")
    assert select_gl_backend() == "egl"
    import os

    assert os.environ["MUJOCO_GL"] == "egl"
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.setattr(ctypes.util, "find_library", lambda name: None)
    with pytest.raises(RenderingUnavailableError, match="libegl1"):
        ensure_headless_gl()
    monkeypatch.setenv("DISPLAY", ":0")
    assert select_gl_backend() == "glfw"
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert select_gl_backend() == "osmesa"
