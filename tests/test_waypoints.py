"""Finishing path on the blade and joint waypoints by IK."""

import numpy as np
import pytest

from planners.parts import BladeGeometry, Workpiece, default_workpiece
from planners.programs import (
    UnreachableWaypointError,
    joint_waypoints,
    weave_path,
    weave_waypoints,
)
from planners.robot import load_robot


@pytest.mark.parametrize("robot_name, count", [("ur10", 44), ("ur5", 7)])
def test_ik_round_trip_on_one_branch(robot_name, count):
    robot = load_robot(robot_name)
    result = weave_waypoints(robot, count, default_workpiece(robot_name))
    assert result.q.shape == (count, 6)
    for q, p, R in zip(result.q, result.path.points_world, result.path.R_world_tool, strict=True):
        T = robot.tcp_pose(q)
        np.testing.assert_allclose(T.translation, p, atol=1e-6)
        np.testing.assert_allclose(T.rotation, R, atol=1e-5)
        robot.check_configuration(q)
    # one branch: the elbow and wrist keep their sign along the path
    assert np.all(np.sign(result.q[:, 2]) == np.sign(result.q[0, 2]))
    assert np.all(np.sign(result.q[:, 4]) == np.sign(result.q[0, 4]))


def test_tool_frames_follow_the_surface():
    workpiece = default_workpiece("ur10")
    path = weave_path(workpiece, 44)
    steps = np.linalg.norm(np.diff(path.points_world, axis=0), axis=1)
    # equal arc length along the surface curve: chords of equal length to < 0.1 %
    assert steps.std() / steps.mean() < 1e-3
    for p, n, R in zip(path.points_world, path.normals_world, path.R_world_tool, strict=True):
        foot = workpiece.closest_point(p)
        assert foot.signed_distance_m == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(R[:, 2], -n, atol=1e-12)  # tool z into the surface
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
    travel = np.diff(path.points_world, axis=0)
    assert np.all(np.sum(travel * path.R_world_tool[:-1, :, 1], axis=1) > 0)  # y along travel


def test_unreachable_point_is_named():
    robot = load_robot("ur5")
    far_away = Workpiece.placed(BladeGeometry(), (1.5, 0.0, 0.05))
    with pytest.raises(UnreachableWaypointError, match=r"waypoint 0 at \[.*\] m .*residual"):
        joint_waypoints(robot, weave_path(far_away, 5))
