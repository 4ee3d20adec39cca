"""The surface frame of a part finished from a given approach direction.

A part's file is in its own *part frame*; the finishing side is a height function in the
*surface frame*, whose z axis is the approach direction a (a unit vector in the part frame,
out of the part towards the tool) and whose origin is the part frame's:
``p_part = R_part_surface @ p_surface``.

Convention for the surface frame's x and y: R_part_surface is the smallest rotation that
carries the part's +z onto a (about the axis z × a, by the angle between them), so a = +z
gives the identity and a tilted approach tilts the part's x and y with it; for a = −z (no
unique smallest rotation) it is the half turn about the part's x axis (x stays, y and z flip).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planners.parts.errors import ApproachDirectionError

DEFAULT_APPROACH = (0.0, 0.0, 1.0)
"""Default approach direction in the part frame: the tool comes from +z."""


def unit_approach(approach: tuple[float, float, float] | np.ndarray,
                  source: str | Path = "approach") -> np.ndarray:
    """``approach`` as a unit 3-vector; ``ApproachDirectionError`` (naming ``source``) unless
    it is a finite, non-zero 3-vector."""
    a = np.asarray(approach, dtype=float).reshape(-1)
    norm = float(np.linalg.norm(a)) if a.size == 3 and np.all(np.isfinite(a)) else 0.0
    if not norm > 1e-12:
        raise ApproachDirectionError(
            source, f"the approach direction must be a finite non-zero 3-vector in the part "
                    f"frame, got {approach!r}")
    return a / norm


def approach_rotation(approach: tuple[float, float, float] | np.ndarray,
                      source: str | Path = "approach") -> np.ndarray:
    """R_part_surface (3, 3) whose z column is the unit approach direction (module docstring
    for x and y)."""
    a = unit_approach(approach, source)
    c = float(a[2])
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    v = np.array([-a[1], a[0], 0.0])  # z × a: axis times sin(angle)
    K = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + K + K @ K / (1.0 + c)


def is_default_approach(approach: tuple[float, float, float] | np.ndarray) -> bool:
    """Whether ``approach`` points along the part's +z (to 1e-9)."""
    a = unit_approach(approach)
    return bool(np.allclose(a, DEFAULT_APPROACH, atol=1e-9))
