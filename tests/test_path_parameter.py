"""The path-parameter planner (planners.trajectory.path_parameter): dense checks of its
trajectories, its v_d against the collocation planner's on the same problem, the waypoints
exact, bad input named.

Tolerances: dense q̈ within 5 % of its bound (bounded at samples of the ramps' motion,
exactly on the interior where q'' is linear in s); tool-speed spread on the
constant-speed stages within 2 %; torque within its bound; TCP within the 1 mm tube; the
waypoints to 1e-9 rad (they are fixed variables; the ramps' output samples reproduce their
motion to ~1e-10 rad). v_d within 1 % of collocation's: both solve the same problem (the
interior spline and the ramps' polynomial paths have fewer degrees of freedom than
collocation's stages). With
part of the interior held on the waypoint spline's arc-length path, v_d within 1 % of the
whole interior optimized: holding is a restriction of the same problem (its global optimum
can only be lower; IPOPT finds local optima of both), and it matters only where the held
stages would set v_d (they are then freed).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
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
from planners.trajectory.path_parameter.checks import ACCELERATION_SLACK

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
    dict(intervals_per_stage=0), dict(ramp_intervals=2.5), dict(ramp_degree=3),
    dict(torque_fraction=1.5),
    dict(path_tolerance_m=-1.0), dict(curvature_bound="yes"), dict(dt_bounds_s=(0.2, 0.1)),
    dict(smoothing=np.nan), dict(jit="no"), dict(free_interior_stages=0),
    dict(free_interior_stages=True)])
def test_bad_options_are_named(options):
    name = next(iter(options))
    with pytest.raises(PlanningError, match=name):
        PathParameterOptions(**options)


def test_bezier_matches_scipy_bernstein_polynomial():
    """The ramp path Q(σ) and its σ-derivatives against SciPy's Bernstein polynomial
    (``BPoly``), an independent implementation, to round-off."""
    from scipy.interpolate import BPoly

    from planners.trajectory.path_parameter.ramp import bezier

    control = np.random.default_rng(3).normal(size=(6, 8))  # degree 7, six joints
    sigma = np.linspace(0.0, 1.0, 17)
    reference = BPoly(control.T[:, None, :], [0.0, 1.0])  # (d + 1, 1 interval, n)
    for k, value in enumerate(bezier(control, sigma)):
        np.testing.assert_allclose(value, reference(sigma, nu=k).T, rtol=1e-12, atol=1e-11)


def test_time_law_is_the_quintic_hermite_of_its_ends():
    """The ramp time law on one interval against SciPy's ``BPoly.from_derivatives`` (the
    quintic through σ, σ̇, σ̈ at both ends): the same polynomial, so σ(t) is C² across
    intervals by construction."""
    from scipy.interpolate import BPoly

    from planners.trajectory.path_parameter.ramp import time_law

    z0, z1, h = np.array([0.1, 2.0, -3.0]), np.array([0.4, 5.0, 7.0]), 0.03
    frac = np.linspace(0.0, 1.0, 11)
    reference = BPoly.from_derivatives([0.0, h], [z0.tolist(), z1.tolist()])
    for k, value in enumerate(time_law(z0, z1, h, frac)):
        np.testing.assert_allclose(value, reference(frac * h, nu=k), rtol=1e-9, atol=1e-9)


def test_ur5_ramp_path_curvature_is_bounded_down_to_rest(ur5_case):
    """The ramps' curvature rows are rows of the path Q(σ), so the bound holds where the tool
    is slow too (``dense_checks`` skips speeds below 5 % of v_d, and the former time-domain
    rows hardly bound them): TCP curvature on dense samples of both ramps from 1 % of v_d up
    (below, eq. 12's interpolation between the output samples, not the path, sets the
    figure), within the bound the planner used (``CurvatureBound`` of the end stages) and the
    slack the dense checks allow q̈ between its rows."""
    from planners.trajectory import waypoint_curve
    from planners.trajectory.collocation import CurvatureBound

    robot, waypoints, traj = ur5_case
    data = robot.new_data()
    points = np.array([robot.tcp_pose(q, data).translation for q in waypoints])
    flags = np.ones(len(waypoints) - 1, dtype=bool)
    flags[[0, -1]] = False
    bound = CurvatureBound().per_stage(waypoint_curve(points), flags)
    kappa_max = max(bound[0], bound[-1])
    ends = traj.t_grid[traj.waypoint_index[[1, -2]]]
    t = np.concatenate([np.linspace(0.0, ends[0], 2001), np.linspace(ends[1], traj.duration_s,
                                                                    2001)])
    sample = traj.sample(t)
    model, frame = robot.model, robot.tcp_frame_id
    v, a = np.empty((t.size, 3)), np.empty((t.size, 3))
    for i, (q, qd, qdd) in enumerate(zip(sample.q, sample.qd, sample.qdd, strict=True)):
        pin.forwardKinematics(model, data, q, qd, qdd)
        pin.updateFramePlacements(model, data)
        v[i] = pin.getFrameVelocity(model, data, frame, pin.LOCAL_WORLD_ALIGNED).linear
        a[i] = pin.getFrameClassicalAcceleration(model, data, frame,
                                                 pin.LOCAL_WORLD_ALIGNED).linear
    speed = np.linalg.norm(v, axis=1)
    slow = speed > 1e-2 * traj.speed_mps
    kappa = np.linalg.norm(np.cross(v[slow], a[slow]), axis=1) / speed[slow] ** 3
    assert kappa.max() <= (1.0 + ACCELERATION_SLACK) * kappa_max, (kappa.max(), kappa_max)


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
