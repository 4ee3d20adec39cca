"""Videos of an episode: MP4 (H.264 through imageio-ffmpeg) or GIF (Pillow), and headless
OpenGL for MuJoCo's renderer."""

from __future__ import annotations

import ctypes.util
import os
from pathlib import Path

import numpy as np

from baselines.files import OutputPathError, check_output_path, write_with

VIDEO_SUFFIXES = (".mp4", ".gif")
VIDEO_FPS = 25.0
"""Frame rate of the videos the command line writes [1/s]."""


class RenderingUnavailableError(RuntimeError):
    """No OpenGL backend can be set up for MuJoCo's offscreen renderer."""


def check_video_path(path: str | Path) -> Path:
    """``path`` if a video can be written there (``.mp4`` or ``.gif``); ``OutputPathError``."""
    return check_output_path(path, VIDEO_SUFFIXES, what="video")


def select_gl_backend() -> str | None:
    """Choose MuJoCo's OpenGL backend before MuJoCo is imported (it reads ``MUJOCO_GL`` once):
    the user's ``MUJOCO_GL`` if set, GLFW where a display exists, else EGL where libEGL is
    installed (then ``MUJOCO_GL=egl`` is set). Returns the backend, None if none is usable."""
    backend = os.environ.get("MUJOCO_GL")
    if backend:
        return backend
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return "glfw"
    if ctypes.util.find_library("EGL") is None:
        return None
    os.environ["MUJOCO_GL"] = "egl"
    return "egl"


def ensure_headless_gl() -> str:
    """``select_gl_backend``, or ``RenderingUnavailableError`` naming the missing library."""
    backend = select_gl_backend()
    if backend is None:
        raise RenderingUnavailableError(
            "rendering needs a display or EGL, and no libEGL was found: install it "
            "(Debian/Ubuntu: apt-get install libegl1 libgl1 libegl-mesa0) or set MUJOCO_GL "
            "(egl, osmesa, glfw)")
    return backend


def save_video(frames: list[np.ndarray], path: str | Path, fps: float = VIDEO_FPS) -> Path:
    """Write (H, W, 3) uint8 frames as ``path`` (.mp4 or .gif by its suffix), atomically."""
    path = check_video_path(path)
    if not frames:
        raise ValueError("no frames were recorded")
    if path.suffix.lower() == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        return write_with(path, lambda tmp: images[0].save(
            tmp, format="GIF", save_all=True, append_images=images[1:],
            duration=int(1000 / fps), loop=0))
    try:
        import imageio.v3 as iio
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise OutputPathError("MP4 needs imageio with imageio-ffmpeg (pip install imageio "
                              "imageio-ffmpeg); or write a .gif") from exc
    # H.264 wants even frame sizes
    even = [f[: f.shape[0] // 2 * 2, : f.shape[1] // 2 * 2] for f in frames]
    return write_with(path, lambda tmp: iio.imwrite(tmp, np.stack(even), fps=fps,
                                                     codec="libx264", extension=".mp4"))
