"""Test setup: headless rendering through EGL where the library is installed."""

import ctypes.util
import os

if "MUJOCO_GL" not in os.environ and ctypes.util.find_library("EGL"):
    os.environ["MUJOCO_GL"] = "egl"  # must be set before mujoco is imported
