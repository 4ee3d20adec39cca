"""The path-parameter planner (planners.trajectory.path_parameter): dense checks of its
trajectories, its v_d against the collocation planner's on the same problem, the waypoints
exact, bad input named.

Tolerances: dense q̈ within 5 % of its bound (bounded at the knots and between them on the
ramps, exactly on the interior where q'' is linear in s); tool-speed spread on the
constant-speed stages within 2 %; torque within its bound; TCP within the 1 mm tube; the
waypoints to 1e-9 rad (they are fixed variables). v_d within 1 % of collocation's: both solve
the same problem (the ramps' Hermite–Simpson grids are collocation's; the interior spline has
fewer degrees of freedom than collocation's, and the ramp speed is held monotone here). With
part of the interior held on the waypoint spline's arc-length path, v_d within 1 % of the
whole interior optimized: holding is a restriction of the same problem (its global optimum
can only be lower; IPOPT finds local optima of both), and it matters only where the held
stages would set v_d (they are then freed).
"""

from __future__ import annotations

import numpy as np
import pytest

from planners.errors import PlanningError
from planners.parts import default_workpiece
from planners.programs import weave_waypoints
from planners.robot import load_robot
from planners.trajectory.path_parameter import (
    PathParameterOptions,
    dense_checks,
    plan_path_parameter,
)

UR5_COLLOCATION_SPEED_MPS = 0.36578  # plan_time_optimal, UR5 blade 7 waypoints (bench)
UR10_COLLOCATION_SPEED_MPS = 0.2508  # plan_time_optimal, UR10 blade 44 waypoints (README)
SPEED_MARGIN = 0.01


@pytest.fixture(scope="module")
def ur5_case():
    robot = load_robot("ur5")
    waypoints = weave_waypoints(robot, 7, default_workpiece("ur5")).q
    return robot, waypoints, plan_path_parameter(robot, waypoints)


def test_ur5_dense_checks_pass(ur5_case):
    robot, waypoints, traj = ur5_case
    checks = dense_checks(robot, traj, waypoints)
    assert checks.failures() == [], checks


def test_ur5_speed_matches_collocation(ur5_case):
    _, _, traj = ur5_case
    assert traj.speed_mps == pytest.approx(UR5_COLLOCATION_SPEED_MPS, rel=SPEED_MARGIN)


def test_ur5_waypoints_exact_and_type(ur5_case):
    robot, waypoints, traj = ur5_case
    q = traj.sample(traj.t_grid[traj.waypoint_index]).q
    np.testing.assert_allclose(q, waypoints, atol=1e-9)
    assert traj.stats.success and traj.duration_s > 0.0
    assert traj.speed_constrained[traj.waypoint_index[1]:traj.waypoint_index[-2] + 1].all()
    path = traj.cartesian_path(robot)  # the rest of the pipeline takes it unchanged
    assert path.speed_mps == traj.speed_mps


def test_ur5_constant_speed_on_the_interior_grid(ur5_case):
    _, _, traj = ur5_case
    speed = traj.tcp_speed_grid_mps[traj.speed_constrained]
    np.testing.assert_allclose(speed, traj.speed_mps, rtol=1e-6)


@pytest.mark.parametrize("options", [
    dict(intervals_per_stage=0), dict(ramp_intervals=2.5), dict(torque_fraction=1.5),
    dict(path_tolerance_m=-1.0), dict(curvature_bound="yes"), dict(dt_bounds_s=(0.2, 0.1)),
    dict(smoothing=np.nan), dict(jit="no"), dict(free_interior_stages=0),
    dict(free_interior_stages=True)])
def test_bad_options_are_named(options):
    name = next(iter(options))
    with pytest.raises(PlanningError, match=name):
        PathParameterOptions(**options)


def test_bad_waypoints_are_named():
    robot = load_robot("ur5")
    waypoints = weave_waypoints(robot, 7, default_workpiece("ur5")).q
    with pytest.raises(PlanningError, match=">= 4 waypoints"):
        plan_path_parameter(robot, waypoints[:3])
    bad = waypoints.copy()
    bad[2, 1] = np.nan
    with pytest.raises(PlanningError, match="not finite"):
        plan_path_parameter(robot, bad)
    with pytest.raises(PlanningError, match="options"):
        plan_path_parameter(robot, waypoints, options={"intervals_per_stage": 4})


@pytest.mark.slow
def test_ur10_blade_44_dense_checks_and_speed():
    robot = load_robot("ur10")
    waypoints = weave_waypoints(robot, 44, default_workpiece("ur10")).q
    traj = plan_path_parameter(robot, waypoints)
    checks = dense_checks(robot, traj, waypoints)
    assert checks.failures() == [], checks
    assert traj.speed_mps >= (1.0 - SPEED_MARGIN) * UR10_COLLOCATION_SPEED_MPS
    assert checks.max_curvature_per_m <= 12.4  # the smooth path (collocation's: 12.0)


@pytest.fixture(scope="module")
def ur10_held_and_whole():
    robot = load_robot("ur10")
    waypoints = weave_waypoints(robot, 16, default_workpiece("ur10")).q  # 13 interior stages
    held = plan_path_parameter(robot, waypoints,
                               options=PathParameterOptions(free_interior_stages=3))
    whole = plan_path_parameter(robot, waypoints,
                                options=PathParameterOptions(free_interior_stages=None))
    return robot, waypoints, held, whole


def test_held_interior_dense_checks_pass(ur10_held_and_whole):
    robot, waypoints, held, _ = ur10_held_and_whole
    checks = dense_checks(robot, held, waypoints)
    assert checks.failures() == [], checks


def test_held_interior_speed_matches_the_whole_interior(ur10_held_and_whole):
    _, _, held, whole = ur10_held_and_whole
    assert held.speed_mps == pytest.approx(whole.speed_mps, rel=SPEED_MARGIN)
