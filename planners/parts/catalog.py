"""Built-in parts and where a part sits in front of each robot by default."""

from __future__ import annotations

from collections.abc import Callable

from planners.parts.blade import BladeGeometry
from planners.parts.cylinder import CylinderSection
from planners.parts.dome import DomeCap
from planners.parts.errors import UnknownPartError
from planners.parts.saddle import SaddlePanel
from planners.parts.surface import HeightSurface
from planners.parts.workpiece import Workpiece

DEFAULT_PART = "blade"

BUILTIN_PARTS: dict[str, Callable[[], HeightSurface]] = {
    "blade": BladeGeometry,
    "saddle": SaddlePanel,
    "dome": DomeCap,
    "cylinder": CylinderSection,
}
"""Names of the built-in parts and the surface each builds (in its own surface frame)."""

DEFAULT_PLACEMENT_M: dict[str, tuple[float, float, float]] = {
    "ur10": (0.85, 0.0, 0.05),
    "ur5": (0.5, 0.0, 0.05),
}
"""Where a part's origin sits in front of each robot by default (robot base frame) [m]."""


def default_placement(robot_name: str) -> tuple[float, float, float]:
    """``DEFAULT_PLACEMENT_M`` of ``robot_name``; ``ValueError`` naming the valid robots."""
    if robot_name not in DEFAULT_PLACEMENT_M:
        raise ValueError(
            f"unknown robot {robot_name!r}; valid robots: {sorted(DEFAULT_PLACEMENT_M)}")
    return DEFAULT_PLACEMENT_M[robot_name]


def builtin_surface(name: str) -> HeightSurface:
    """The surface of built-in part ``name``; ``UnknownPartError`` (a ``ValueError``) naming
    the built-in parts."""
    if name not in BUILTIN_PARTS:
        raise UnknownPartError(name, f"unknown built-in part; built-in parts: "
                                     f"{sorted(BUILTIN_PARTS)}")
    return BUILTIN_PARTS[name]()


def default_workpiece(robot_name: str, part: str = DEFAULT_PART) -> Workpiece:
    """Built-in ``part`` at ``robot_name``'s default placement."""
    return Workpiece.placed(builtin_surface(part), default_placement(robot_name), name=part)
