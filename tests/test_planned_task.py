"""The shipped default task against a fresh plan, and its two path geometries."""

import numpy as np
import pytest

from planners.robot import load_robot
from surface_finish_env.planned_task import (
    PlannedTaskData,
    plan_weave_task,
    shipped_planner_options,
    shipped_task_file,
)


@pytest.fixture(scope="module")
def shipped() -> PlannedTaskData:
    return PlannedTaskData.load(shipped_task_file("ur10"))


@pytest.mark.slow
def test_shipped_plan_matches_the_planner(shipped):
    """Regenerate with scripts/regenerate_planned_tasks.py when this fails after a planner
    change. IPOPT converges to tol 1e-8 in the scaled variables: v_d agrees to far better
    than 1e-5 relative on any machine, and the trajectory samples to micrometres."""
    fresh, trajectory = plan_weave_task(load_robot("ur10"), **shipped_planner_options())
    assert trajectory.stats.success
    assert fresh.curvature_bounded and shipped.curvature_bounded
    assert fresh.speed_mps == pytest.approx(shipped.speed_mps, rel=1e-5)
    np.testing.assert_allclose(fresh.waypoints_q, shipped.waypoints_q, atol=1e-9)
    np.testing.assert_allclose(fresh.trajectory_points_world, shipped.trajectory_points_world,
                               atol=1e-5)


def test_waypoint_path_passes_the_waypoints_at_v_d(shipped):
    robot = load_robot("ur10")
    task = shipped.task("waypoint-curve")
    path = task.path
    assert path.speed_mps == shipped.speed_mps
    for q in shipped.waypoints_q:
        T = robot.tcp_pose(q)
        foot = path.project(T.translation)
        assert foot.distance_m < 1e-6
        np.testing.assert_allclose(path.tool_axis(foot.scaled_arc_length), T.rotation[:, 2],
                                   atol=1e-6)
    np.testing.assert_allclose(robot.tcp_pose(task.q_start).translation, path.position(0.0),
                               atol=1e-9)


@pytest.mark.parametrize("robot_name", ["ur10", "ur5"])
def test_trajectory_path_is_smooth_and_near_the_waypoint_path(robot_name):
    """The default task's path (the optimizer's own, Algorithm 1 on its dense samples) lies
    within the planner's 1 mm tolerance of the waypoint curve and, planned with the curvature
    bound (1.5 x the waypoint curve's + 1 1/m, checked on dense samples of eq. 12 with 2 %
    slack), bends at most 2 x as sharply as the waypoint curve over its whole length, rest
    ends included; Algorithm 1's spline through 20 samples per stage adds < 0.5 1/m (the
    margin to 2 x is the issue's acceptance bound, not a tuning)."""
    data = PlannedTaskData.load(shipped_task_file(robot_name))
    curve, optimal = data.task("waypoint-curve").path, data.task("trajectory").path
    s = np.linspace(0.0, optimal.duration_s, 8000)
    distance = np.array([curve.project(p).distance_m for p in optimal.position(s[::20])])
    assert distance.max() <= data.max_path_deviation_m + 1e-5 <= 1e-3 + 1e-5

    def curvature(path, s):
        return np.linalg.norm(path.tangent_derivative(s), axis=1) / path.speed_mps**2

    k_curve = curvature(curve, np.linspace(0.0, curve.duration_s, 8000))
    assert k_curve.max() < 10.0  # [1/m]: the blade's own bending
    assert curvature(optimal, s).max() <= 2.0 * k_curve.max()


def test_unknown_path_source_is_named(shipped):
    with pytest.raises(ValueError, match=r"valid: \['waypoint-curve', 'trajectory'\]"):
        shipped.task("straight")
