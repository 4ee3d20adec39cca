"""The weave: one pass along a part's long axis, weaving across it (the paper's blade path).

In the surface frame, with the footprint's bounding rectangle of half-extents (a, b) along its
long and short axes about its centre (u₀, w₀): u runs over ±``length_fraction`` a and
w(u) = w₀ + b (``offset_fraction`` + ``amplitude_fraction`` sin(π u / u_end)). The default
fractions put the blade's path where the paper's figure has it: along the span over ±0.22 m of
its 0.6 m, weaving ±30 mm across the chord about 20 mm off its centre line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.parts.catalog import default_workpiece
from planners.parts.workpiece import Workpiece
from planners.programs.joint_waypoints import FinishingPath, JointWaypoints, joint_waypoints
from planners.robot import RobotModel

DEFAULT_WAYPOINT_COUNT = 44
"""Waypoints on the weave: the paper's 44 surface points on the blade (Sec. 7)."""


@dataclass(frozen=True)
class WeavePattern:
    """A weave along the footprint's long axis, in fractions of its half-extents (module
    docstring)."""

    length_fraction: float = 11.0 / 15.0  # of the long half-extent: the blade's ±0.22 m of 0.3
    offset_fraction: float = 1.0 / 6.0  # of the short half-extent: 20 mm of the blade's 120
    amplitude_fraction: float = 0.25  # of the short half-extent: 30 mm of 120

    def __post_init__(self) -> None:
        if not 0.0 < self.length_fraction < 1.0:
            raise ValueError(f"length_fraction must lie in (0, 1), got {self.length_fraction}")
        reach = abs(self.offset_fraction) + abs(self.amplitude_fraction)
        if not (np.isfinite(reach) and reach < 1.0):
            raise ValueError("|offset_fraction| + |amplitude_fraction| must be < 1 (inside the "
                             f"footprint), got {reach}")


def weave_path(workpiece: Workpiece, count: int = DEFAULT_WAYPOINT_COUNT,
               pattern: WeavePattern = WeavePattern()) -> FinishingPath:  # noqa: B008
    """``count`` surface points, equally spaced in arc length along the weave, with tool frames
    (z into the surface, y along the travel)."""
    if count < 2:
        raise ValueError(f"count must be >= 2, got {count}")
    surface = workpiece.surface
    x0, x1, y0, y1 = surface.bounds_m
    centre = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)])
    half = np.array([0.5 * (x1 - x0), 0.5 * (y1 - y0)])
    long_axis = int(np.argmax(half))  # 0: along x, 1: along y
    a, b = half[long_axis], half[1 - long_axis]
    u_end = pattern.length_fraction * a

    def plan_xy(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        w = b * (pattern.offset_fraction + pattern.amplitude_fraction * np.sin(np.pi * u / u_end))
        xy = [None, None]
        xy[long_axis] = centre[long_axis] + u
        xy[1 - long_axis] = centre[1 - long_axis] + w
        return xy[0], xy[1]

    u_dense = np.linspace(-u_end, u_end, 4001)
    p_dense, _ = workpiece.surface_point(*plan_xy(u_dense))
    s_dense = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p_dense, axis=0), axis=1))])
    u = np.interp(np.linspace(0.0, s_dense[-1], count), s_dense, u_dense)
    inside = surface.inside(*plan_xy(u))
    if not inside.all():
        i = int(np.flatnonzero(~inside)[0])
        raise ValueError(f"weave point {i} lies outside the footprint of {workpiece.name}")
    points, normals = workpiece.surface_point(*plan_xy(u))
    eps = 1e-6  # direction of travel: central difference of the surface curve
    ahead, _ = workpiece.surface_point(*plan_xy(u + eps))
    behind, _ = workpiece.surface_point(*plan_xy(u - eps))
    return FinishingPath.along(points, normals, ahead - behind)


def weave_waypoints(
    robot: RobotModel, count: int = DEFAULT_WAYPOINT_COUNT, workpiece: Workpiece | None = None,
    pattern: WeavePattern = WeavePattern(),  # noqa: B008
) -> JointWaypoints:
    """Joint waypoints of ``count`` points of the weave on ``workpiece`` (default: the blade
    at ``robot``'s default placement)."""
    workpiece = default_workpiece(robot.name) if workpiece is None else workpiece
    return joint_waypoints(robot, weave_path(workpiece, count, pattern))
