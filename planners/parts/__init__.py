"""Parts: surface models of what is finished, and their placement in the robot's world.

A part's finishing side is a ``HeightSurface`` (z = h(x, y) in its surface frame, z along the
approach direction); a ``Workpiece`` places it in the robot base frame and answers closest-point
queries. No simulator here: the env builds its collision geometry from the same surface.
"""

from planners.parts.blade import BladeGeometry
from planners.parts.catalog import (
    BUILTIN_PARTS,
    DEFAULT_PART,
    DEFAULT_PLACEMENT_M,
    builtin_surface,
    default_placement,
    default_workpiece,
)
from planners.parts.surface import HeightSurface
from planners.parts.workpiece import SurfaceProjection, Workpiece, placement_pose

__all__ = [
    "BUILTIN_PARTS",
    "DEFAULT_PART",
    "DEFAULT_PLACEMENT_M",
    "BladeGeometry",
    "HeightSurface",
    "SurfaceProjection",
    "Workpiece",
    "builtin_surface",
    "default_placement",
    "default_workpiece",
    "placement_pose",
]
