"""The eq. 12 interpolant, the waypoint curve distance and the Cartesian path of §3-4."""

from __future__ import annotations

import numpy as np
import pytest
from planner_cases import ik_waypoints
from scipy.interpolate import CubicSpline

from planners.errors import PlanningError
from planners.robot import load_robot
from planners.trajectory import distance_to_curve, hermite_simpson_sample
from planners.trajectory.collocation import plan_time_optimal


def test_interpolant_reproduces_a_cubic_exactly():
    """Hermite–Simpson is exact for cubic q (quadratic q̇, linear q̈) on any grid."""
    rng = np.random.default_rng(3)
    t_grid = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.3, 7))])
    coef = rng.normal(size=(4, 6))

    def q(t, d=0):
        poly = [np.polynomial.Polynomial(coef[:, j]).deriv(d) for j in range(6)]
        return np.stack([p(t) for p in poly], axis=-1)

    t_mid = 0.5 * (t_grid[1:] + t_grid[:-1])
    t = rng.uniform(0.0, t_grid[-1], 200)
    s = hermite_simpson_sample(t_grid, q(t_grid), q(t_grid, 1), q(t_grid, 2), q(t_mid, 1),
                               q(t_mid, 2), t)
    np.testing.assert_allclose(s.q, q(t), atol=1e-12)
    np.testing.assert_allclose(s.qd, q(t, 1), atol=1e-11)
    np.testing.assert_allclose(s.qdd, q(t, 2), atol=1e-10)


def test_interpolant_is_not_exact_for_a_quartic():
    """The previous test can fail: a quartic q is not reproduced between nodes."""
    t_grid = np.linspace(0.0, 1.0, 3)
    t_mid = 0.5 * (t_grid[1:] + t_grid[:-1])

    def q(t, d=0):
        return np.polynomial.Polynomial([0, 0, 0, 0, 1.0]).deriv(d)(t)[:, None]

    t = np.array([0.1, 0.3, 0.6])
    s = hermite_simpson_sample(t_grid, q(t_grid), q(t_grid, 1), q(t_grid, 2), q(t_mid, 1),
                               q(t_mid, 2), t)
    assert np.max(np.abs(s.q - q(t))) > 1e-4


def test_distance_to_curve_on_a_circle():
    phi = np.linspace(0.0, np.pi, 40)
    radius = 0.5
    curve = CubicSpline(radius * phi, np.stack([radius * np.cos(phi), radius * np.sin(phi),
                                                np.zeros_like(phi)], axis=1))
    angles = np.linspace(0.2, 2.9, 25)
    offsets = np.linspace(-0.01, 0.01, 25)
    points = np.stack([(radius + offsets) * np.cos(angles), (radius + offsets) * np.sin(angles),
                       np.zeros_like(angles)], axis=1)
    # spline error of the circle at 40 knots ~ 1e-7 m
    np.testing.assert_allclose(distance_to_curve(curve, points), np.abs(offsets), atol=1e-6)


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur5")


@pytest.fixture(scope="module")
def trajectory(robot):
    return plan_time_optimal(robot, ik_waypoints(robot, 5, scale=0.4), intervals_per_stage=8,
                             jit=False)


def test_sample_clips_and_matches_grid(trajectory):
    s = trajectory.sample(np.array([-1.0, trajectory.duration_s + 1.0]))
    np.testing.assert_allclose(s.q, trajectory.q_grid[[0, -1]], atol=1e-8)
    np.testing.assert_allclose(s.qd, 0.0, atol=1e-8)


def test_cartesian_path_has_constant_speed(trajectory, robot):
    """|dP̄/ds̄| = v_d. The re-interpolation error falls as (arc-length step)³; 4000 segments
    (0.05 mm) give ~1e-7 inside. The spline's not-a-knot end conditions are worse, so the
    first and last 1 % are checked at 1e-5."""
    path = trajectory.cartesian_path(robot, n_segments=4000)
    assert path.speed_mps == trajectory.speed_mps
    s_bar = np.linspace(0.0, path.duration_s, 20001)
    speed = np.linalg.norm(path.tangent(s_bar), axis=1)
    inner = slice(200, -200)
    np.testing.assert_allclose(speed[inner], trajectory.speed_mps, rtol=1e-6)
    np.testing.assert_allclose(speed, trajectory.speed_mps, rtol=1e-5)
    # The path starts and ends at the first and last waypoint's TCP position.
    start, end = robot.tcp_pose(trajectory.q_grid[0]), robot.tcp_pose(trajectory.q_grid[-1])
    np.testing.assert_allclose(path.position(0.0), start.translation, atol=1e-9)
    np.testing.assert_allclose(path.position(path.duration_s), end.translation, atol=1e-9)
    # Tool axes are the TCP z axes (down for these waypoints).
    np.testing.assert_allclose(path.tool_axis(0.0), start.rotation[:, 2], atol=1e-6)


def test_cartesian_path_projection_of_normal_offsets(trajectory, robot):
    """A point 1 mm off along a normal projects back to its foot point. ``project`` works on a
    0.5 mm chord table whose error grows as the radius of curvature falls; this path bends down
    to ~1 cm radius between grid points, which leaves ~3 µm: atol 1e-5 m."""
    path = trajectory.cartesian_path(robot)
    for s_bar in np.linspace(0.1, 0.9, 7) * path.duration_s:
        tangent = path.unit_tangent(s_bar)
        normal = np.cross(tangent, path.tool_axis(s_bar))
        normal /= np.linalg.norm(normal)
        proj = path.project(path.position(s_bar) + 1e-3 * normal)
        np.testing.assert_allclose(proj.point_world, path.position(s_bar), atol=1e-5)
        assert proj.distance_m == pytest.approx(1e-3, abs=1e-5)


def test_cartesian_path_length_is_the_tcp_path_length(trajectory, robot):
    """Arc length of the path from 2000 samples = chord sum of 8001 samples (both converge to
    the TCP path length; chord error ~ (step)² κ² / 24 ≈ 1e-7 relative)."""
    path = trajectory.cartesian_path(robot, n_samples=2000)
    points = np.array([robot.tcp_pose(q).translation
                       for q in trajectory.sample(np.linspace(0, trajectory.duration_s, 8001)).q])
    chord = np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1))
    assert path.length_m == pytest.approx(chord, rel=1e-5)
    with pytest.raises(PlanningError, match="n_samples"):
        trajectory.cartesian_path(robot, n_samples=1)
