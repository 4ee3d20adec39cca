"""The shipped default task against a fresh plan, and its two path geometries."""

import numpy as np
import pytest

from planners.robot import load_robot
from surface_finish_env.planned_task import PlannedTaskData, plan_weave_task, shipped_task_file


@pytest.fixture(scope="module")
def shipped() -> PlannedTaskData:
    return PlannedTaskData.load(shipped_task_file("ur10"))


@pytest.mark.slow
def test_shipped_plan_matches_the_planner(shipped):
    """Regenerate with scripts/regenerate_planned_tasks.py when this fails after a planner
    change. IPOPT converges to tol 1e-8 in the scaled variables: v_d agrees to far better
    than 1e-5 relative on any machine, and the trajectory samples to micrometres."""
    fresh, trajectory = plan_weave_task(load_robot("ur10"))
    assert trajectory.stats.success
    assert fresh.speed_mps == pytest.approx(shipped.speed_mps, rel=1e-5)
    np.testing.assert_allclose(fresh.waypoints_q, shipped.waypoints_q, atol=1e-9)
    np.testing.assert_allclose(fresh.trajectory_points_world, shipped.trajectory_points_world,
                               atol=1e-5)


def test_waypoint_path_passes_the_waypoints_at_v_d(shipped):
    robot = load_robot("ur10")
    task = shipped.task("waypoints")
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


def test_trajectory_path_stays_near_the_waypoint_path_but_turns_sharply(shipped):
    """Why the env follows the waypoint curve: the optimal trajectory's own path lies within
    the planner's 1 mm tolerance of it, but runs straight between waypoints and turns at each
    one, with a curvature far above the part's."""
    smooth, sharp = shipped.task("waypoints").path, shipped.task("trajectory").path
    s = np.linspace(0.0, sharp.duration_s, 4000)
    distance = np.array([smooth.project(p).distance_m for p in sharp.position(s[::20])])
    assert distance.max() <= shipped.max_path_deviation_m + 1e-5

    def curvature(path, s):
        return np.linalg.norm(path.tangent_derivative(s), axis=1) / path.speed_mps**2

    inner = slice(200, -200)  # away from the rest ends
    k_smooth = curvature(smooth, np.linspace(0.0, smooth.duration_s, 4000))[inner]
    k_sharp = curvature(sharp, s)[inner]
    assert k_smooth.max() < 10.0  # [1/m]: the blade's own bending
    assert k_sharp.max() > 5.0 * k_smooth.max()


def test_unknown_path_source_is_named(shipped):
    with pytest.raises(ValueError, match=r"valid: \['waypoints', 'trajectory'\]"):
        shipped.task("straight")
