"""Whether a placed part lies within a robot's reach."""

from __future__ import annotations

import numpy as np

from planners.parts.errors import OutOfReachError
from planners.parts.workpiece import Workpiece

ROBOT_REACH_M: dict[str, tuple[float, tuple[float, float, float]]] = {
    "ur10": (1.30, (0.0, 0.0, 0.1273)),
    "ur5": (0.85, (0.0, 0.0, 0.089159)),
}
"""Per robot: its catalogue reach [m] (shoulder axis to the tool flange) and its reach centre,
the shoulder joint, in the base frame [m] (the URDF's d1)."""

TOOL_FLANGE_OFFSET_M = 0.165
"""Pad tip to tool flange along the tool axis (spindle 0.15 m + pad radius 0.015 m, the
default ``ToolSpec``): the flange sits this far off the surface along its normal."""

REACH_SAMPLES_PER_SIDE = 41
"""Samples a side of the footprint's bounding rectangle at which ``check_reach`` looks."""


def check_reach(workpiece: Workpiece, robot_reach_m: float,
                base_world: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0), *,
                tool_offset_m: float = 0.0,
                samples_per_side: int = REACH_SAMPLES_PER_SIDE) -> float:
    """The largest distance [m] from ``base_world`` (the robot's reach centre, world frame [m])
    to a point of the part's footprint, offset ``tool_offset_m`` [m] along its outward normal
    (e.g. to the wrist centre); ``OutOfReachError`` naming the part and the farthest point if
    it exceeds ``robot_reach_m`` [m]."""
    if not (np.isfinite(robot_reach_m) and robot_reach_m > 0.0):
        raise ValueError(f"robot_reach_m must be positive, got {robot_reach_m}")
    base = np.asarray(base_world, dtype=float).reshape(3)
    x0, x1, y0, y1 = workpiece.surface.bounds_m
    X, Y = np.meshgrid(np.linspace(x0, x1, samples_per_side),
                       np.linspace(y0, y1, samples_per_side))
    inside = workpiece.surface.inside(X, Y)
    points, normals = workpiece.surface_point(X[inside], Y[inside])
    points = points + tool_offset_m * normals
    distances = np.linalg.norm(points - base, axis=1)
    far = int(np.argmax(distances))
    if distances[far] > robot_reach_m:
        p = points[far]
        raise OutOfReachError(
            workpiece.name, f"the part's point ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m (world) "
                            f"lies {distances[far]:.3f} m from the robot base at "
                            f"{tuple(round(float(v), 3) for v in base)}, beyond its reach of "
                            f"{robot_reach_m:.3f} m: place the part closer")
    return float(distances[far])


def check_robot_reach(workpiece: Workpiece, robot_name: str) -> float:
    """``check_reach`` with robot ``robot_name``'s reach and shoulder (``ROBOT_REACH_M``), the
    flange ``TOOL_FLANGE_OFFSET_M`` off the surface; a robot not in the table is not checked
    (returns NaN)."""
    if robot_name not in ROBOT_REACH_M:
        return float("nan")
    reach, shoulder = ROBOT_REACH_M[robot_name]
    return check_reach(workpiece, reach, shoulder, tool_offset_m=TOOL_FLANGE_OFFSET_M)
