"""The finishing task handed to the env: the desired path, its start configuration, the part."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.cartesian_path import ArcLengthPath
from planners.parts import Workpiece, default_workpiece
from planners.programs import DEFAULT_WAYPOINT_COUNT, weave_waypoints
from planners.robot import RobotModel


@dataclass(frozen=True)
class FinishingTask:
    """What the env asks the robot to do.

    ``path`` is the desired TCP path with its constant speed v_d (``path.speed_mps``) and the
    desired tool axis; ``q_start`` [rad] puts the TCP on ``path.position(0)``; ``workpiece`` is
    where the plan assumes the part is (the env may displace the real one: registration error).
    """

    path: ArcLengthPath
    q_start: np.ndarray
    workpiece: Workpiece
    waypoints_q: np.ndarray | None = None  # (N, 6) joint waypoints the path was made from


def waypoint_curve_path(
    points_world: np.ndarray, tool_axes_world: np.ndarray, speed_mps: float
) -> ArcLengthPath:
    """Algorithm 1 on the waypoints' TCP positions [m] with their tool axes, at ``speed_mps``
    [m/s]: 20 equal arc-length segments per waypoint interval (860 for 44 waypoints;
    the paper says 880)."""
    return ArcLengthPath.from_points(points_world, speed_mps, 20 * (len(points_world) - 1),
                                     tool_axes_world)


def spline_task(robot: RobotModel, speed_mps: float = 0.1,
                count: int = DEFAULT_WAYPOINT_COUNT,
                workpiece: Workpiece | None = None) -> FinishingTask:
    """The task without the planner: the arc-length spline through the weave's surface
    waypoints on ``workpiece`` (default: the blade at the robot's default placement) at
    ``speed_mps`` [m/s], tool axis along the surface normal."""
    workpiece = default_workpiece(robot.name) if workpiece is None else workpiece
    waypoints = weave_waypoints(robot, count, workpiece)
    path = waypoint_curve_path(waypoints.path.points_world, -waypoints.path.normals_world,
                               speed_mps)
    return FinishingTask(path, waypoints.q[0].copy(), workpiece, waypoints.q)
