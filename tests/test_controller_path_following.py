"""PathFollowingController and NaiveController: the feedforward-only command on the nominal path,
input checks, the path end, and closed-loop runs on the kinematic UR10 plant of
``controller_harness`` (125 Hz, 6 ms servo lag, 4000 N/m pad on a curved workpiece).

Nominal command: the start pose is solved to 1e-13 by IK, so the feedback terms are ~1e-12 and
the exact inverse reproduces the twist to rounding; the expected angular velocity is a central
difference (h = 1e-5 s) of the desired frame, accurate to ~1e-9 rad/s (tolerance 1e-8).
Closed-loop bounds are the task's: lateral path error RMSE <= 0.5 mm, speed within 1 %, force
RMSE <= 1 N after settling, landing from 10 mm at <= 5 mm/s and >= 3x gentler than the naive
controller with no force above 2 f_d.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from controller_harness import (
    DT,
    LAG_S,
    SPEED,
    Surface,
    desired_rotation,
    lateral_errors,
    robot,
    simulate,
    start_configuration,
    weave_path,
)

from planners.cartesian_path import ArcLengthPath
from planners.controller import (
    ControllerGains,
    NaiveController,
    PathFollowingController,
)
from planners.controller.orientation import base_angular_velocity, velocity_direction_angles

F_D = 10.0
SURFACE = Surface()


@pytest.fixture(scope="module")
def path():
    return weave_path(SURFACE)


def world_twist(q, qd):
    rob = robot()
    data = rob.model.createData()
    pin.framesForwardKinematics(rob.model, data, q)
    J = pin.computeFrameJacobian(rob.model, data, q, rob.tcp_frame_id, pin.LOCAL_WORLD_ALIGNED)
    twist = J @ qd
    return twist[:3], twist[3:]


@pytest.mark.parametrize("hold_tool_axis", [True, False])
def test_nominal_pose_gives_feedforward_only_command(path, hold_tool_axis):
    s = 2.0
    q = start_configuration(path, s=s)
    # the paper's law: always v_d (no travel gate), point values of P̄' and P̄'' (no reference
    # filter), travel along the tangent at s̄_c (no lookahead)
    paper = ControllerGains(travel_ramp_s=0.0, reference_filter_s=0.0, travel_lookahead_s=0.0)
    controller = PathFollowingController(robot(), path, paper, hold_tool_axis=hold_tool_axis)
    controller.reset(q)
    assert controller.scaled_arc_length == pytest.approx(s, abs=1e-9)
    command = controller.command(q, F_D, True, DT)
    assert abs(command.e_1) < 1e-11 and abs(command.e_2) < 1e-11
    assert np.linalg.norm(command.dc_world) < 1e-12
    assert command.v_f == 0.0 and not command.done
    assert command.velocity_scale == 1.0
    v, w = world_twist(q, command.joint_velocity)
    # v_d along the unit tangent (|P̄'| itself matches v_d only to the arc-length fit, ~3e-7)
    np.testing.assert_allclose(v, SPEED * path.unit_tangent(command.scaled_arc_length),
                               atol=1e-12)
    h = 1e-5
    if hold_tool_axis:  # the desired frame's angular velocity per unit s̄
        R = desired_rotation(path, s)
        dR = (desired_rotation(path, s + h) - desired_rotation(path, s - h)) / (2 * h)
        expected = pin.unSkew(dR @ R.T)
    else:  # eq. 30 with u_j = ε_j = dθ_d/dt, dψ_d/dt of the path tangent
        a, b = (velocity_direction_angles(path.tangent(s + k)) for k in (h, -h))
        angles = velocity_direction_angles(path.tangent(s))
        expected = base_angular_velocity((a.theta - b.theta) / (2 * h),
                                         (a.psi - b.psi) / (2 * h), angles.theta)
    assert np.linalg.norm(expected) > 0.05  # the path turns here
    # at exactly v_d the tool covers s̄ at ds̄/dt = v_d / |P̄'| (1 up to the arc-length fit)
    np.testing.assert_allclose(w, expected * SPEED / np.linalg.norm(path.tangent(s)), atol=1e-8)


@pytest.mark.parametrize("cls", [PathFollowingController, NaiveController])
def test_travel_waits_for_contact_then_ramps_to_v_d(path, cls):
    """Beyond the paper: no feed until the force reaches 80 % of its target, then a linear
    ramp over travel_ramp_s to v_d; the feed stops again while off the part. (Without the
    travel lookahead the command is along the tangent at s̄_c exactly, which this projects on.)"""
    gains = ControllerGains(travel_lookahead_s=0.0)
    q = start_configuration(path, s=2.0)
    controller = cls(robot(), path, gains)
    controller.reset(q)

    def speed(force: float, contact: bool) -> float:
        v, _ = world_twist(q, controller.command(q, force, contact, DT).joint_velocity)
        return float(v @ path.unit_tangent(controller.scaled_arc_length))

    assert speed(0.0, False) == pytest.approx(0.0, abs=1e-12)
    assert speed(0.5 * F_D, True) == pytest.approx(0.0, abs=1e-12)  # too light yet
    ramp = [speed(F_D, True) for _ in range(int(gains.travel_ramp_s / DT) + 2)]
    assert ramp[0] == pytest.approx(SPEED * DT / gains.travel_ramp_s, rel=1e-6)
    assert ramp[-1] == pytest.approx(SPEED, rel=1e-6)
    assert np.all(np.diff(ramp) >= -1e-12)
    assert speed(0.0, False) == pytest.approx(SPEED * (1 - DT / gains.travel_ramp_s), rel=1e-6)


@pytest.mark.parametrize("cls", [PathFollowingController, NaiveController])
def test_the_reference_point_is_the_closest_and_the_command_closes_the_gap(path, cls):
    """Off the path by 4 mm sideways (and 2 mm above it), one command of each controller:
    s̄_c is the path's closest point (eq. 20), checked against a brute-force search on
    dense samples; DC is p_c - P̄(s̄_c) (eq. 21) with p_c the TCP by forward kinematics; and
    the commanded TCP velocity has a component back toward the path (DC decays)."""
    rob = robot()
    q = start_configuration(path, s=2.0, lateral_m=0.004, height_m=0.002)
    p_c = rob.tcp_pose(q).translation
    controller = cls(rob, path)
    controller.reset(q)
    command = controller.command(q, F_D, True, DT)
    s_dense = np.linspace(1.5, 2.5, 200_001)  # 5 µs of s̄: 0.25 µm of path at v_d
    closest = s_dense[np.argmin(np.linalg.norm(path.position(s_dense) - p_c, axis=1))]
    assert command.scaled_arc_length == pytest.approx(closest, abs=2e-5)
    np.testing.assert_allclose(command.dc_world, p_c - path.position(command.scaled_arc_length),
                               atol=1e-9)
    v, _ = world_twist(q, command.joint_velocity)
    tangent = path.tangent(command.scaled_arc_length)
    tangent = tangent / np.linalg.norm(tangent)
    lateral = command.dc_world - (command.dc_world @ tangent) * tangent
    z_tool = rob.tcp_pose(q).rotation[:, 2]
    lateral -= (lateral @ z_tool) * z_tool  # along the tool axis is the force loop's
    assert v @ lateral < 0.0


def test_input_checks(path):
    rob = robot()
    controller = PathFollowingController(rob, path)
    q = start_configuration(path, s=1.0)
    with pytest.raises(RuntimeError, match="reset"):
        controller.command(q, F_D, True, DT)
    controller.reset(q)
    bad = q.copy()
    bad[2] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        controller.command(bad, F_D, True, DT)
    with pytest.raises(ValueError, match="shape"):
        controller.command(q[:5], F_D, True, DT)
    with pytest.raises(ValueError, match="normal_force_N"):
        controller.command(q, float("nan"), True, DT)
    with pytest.raises(ValueError, match="dt"):
        controller.command(q, F_D, True, 0.0)
    with pytest.raises(ValueError, match="beta_s"):
        ControllerGains(beta_s=1.0)
    with pytest.raises(ValueError, match="k_fp"):
        ControllerGains(k_fp=float("nan"))
    points = path.position(np.linspace(0.0, path.duration_s, 9))
    no_axes = ArcLengthPath.from_points(points, SPEED)
    with pytest.raises(ValueError, match="tool_axes_world"):
        PathFollowingController(rob, no_axes)
    with pytest.raises(ValueError, match="tool_axes_world"):
        NaiveController(rob, no_axes)
    PathFollowingController(rob, no_axes, hold_tool_axis=False)  # the paper's law needs none


@pytest.mark.parametrize("cls", [PathFollowingController, NaiveController])
def test_path_end_stops_and_lifts_off(path, cls):
    controller = cls(robot(), path)
    q0 = start_configuration(path, s=path.duration_s - 0.3)
    result = simulate(controller, q0, SURFACE, 4.0, stop_when_done=False)
    done = result.done
    assert done.any() and np.all(done[np.argmax(done):])  # latched
    i = int(np.argmax(done)) + 5
    v, w = world_twist(result.q[i], result.joint_velocity_cmd[i])
    z_tool = result.R_world_tool[i][:, 2]
    g = ControllerGains()
    np.testing.assert_allclose(v, -g.lift_off_speed_mps * z_tool, atol=1e-12)
    np.testing.assert_allclose(w, 0.0, atol=1e-12)
    # after lifting, the TCP rests lift_off_height above the end point, out of contact
    assert not result.in_contact[-1]
    assert np.linalg.norm(result.v_world[-1]) < 1e-6
    height = (path.position(path.duration_s) - result.p_world[-1]) @ z_tool
    # the command stops within one period of the height, and the servo's first-order lag
    # coasts on by v τ after it does
    assert height == pytest.approx(g.lift_off_height_m,
                                   abs=g.lift_off_speed_mps * (DT + LAG_S))


@pytest.fixture(scope="module")
def nominal_runs(path):
    """Closed-loop runs from the path start, touching the surface with zero force."""
    q0 = start_configuration(path, s=0.0)
    rob = robot()
    return {
        "held": simulate(PathFollowingController(rob, path), q0, SURFACE, path.duration_s + 1),
        "paper": simulate(PathFollowingController(rob, path, hold_tool_axis=False), q0,
                          SURFACE, path.duration_s + 1),
    }


def test_closed_loop_tracking_speed_and_force(path, nominal_runs):
    result = nominal_runs["held"]
    settled = (result.t > 2.0) & ~result.done
    assert settled.sum() > 400
    lateral = lateral_errors(path, result.p_world[settled])
    assert np.sqrt(np.mean(lateral**2)) <= 0.5e-3
    speed = np.linalg.norm(result.v_world[settled], axis=1)
    assert np.all(np.abs(speed / SPEED - 1.0) <= 0.01)
    assert np.sqrt(np.mean((result.force[settled] - F_D) ** 2)) <= 1.0
    assert result.in_contact[settled].all()
    assert result.done[-1]  # reached the end


def test_tool_axis_hold_keeps_tool_on_the_normal(nominal_runs):
    """Across the curved surface the normal rolls about the tangent by ~±10°: the paper's
    two-angle law lets the tool tilt with it, the third-DOF law holds it."""
    held, paper = nominal_runs["held"], nominal_runs["paper"]
    settled_held = (held.t > 0.5) & ~held.done
    settled_paper = (paper.t > 0.5) & ~paper.done
    assert np.max(np.abs(held.e_axis[settled_held])) < np.radians(0.1)
    assert np.max(np.abs(paper.e_axis[settled_paper])) > np.radians(3.0)


def test_landing_from_10_mm(path):
    rob = robot()
    q0 = start_configuration(path, s=0.0, height_m=0.010)
    ours = simulate(PathFollowingController(rob, path), q0, SURFACE, 4.0)
    naive = simulate(NaiveController(rob, path), q0, SURFACE, 4.0)
    assert ours.impact_time is not None and naive.impact_time is not None
    assert 0.0 < ours.impact_normal_velocity <= 5e-3
    assert ours.peak_force_after_impact <= 2 * F_D
    assert naive.impact_normal_velocity >= 3 * ours.impact_normal_velocity
    # after landing, the force settles to the target
    after = ours.t > ours.impact_time + 1.5
    assert np.sqrt(np.mean((ours.force[after] - F_D) ** 2)) <= 1.0


def test_naive_tracks_nominal_path(path):
    q0 = start_configuration(path, s=0.0)
    result = simulate(NaiveController(robot(), path), q0, SURFACE, 3.0)
    settled = result.t > 2.0
    lateral = lateral_errors(path, result.p_world[settled])
    assert np.sqrt(np.mean(lateral**2)) <= 0.5e-3
    assert np.sqrt(np.mean((result.force[settled] - F_D) ** 2)) <= 1.0


def test_a_governed_heading_at_rest_gives_a_finite_command(path, monkeypatch):
    """Off the part the travel gate holds the feed at 0 (ds̄/dt = 0) while the heading
    governor may still be turning the reference: the command stays finite."""
    from planners.controller.heading import GovernedHeading, HeadingGovernor

    q = start_configuration(path, s=2.0)
    controller = PathFollowingController(robot(), path)
    controller.reset(q)
    n = np.array([0.0, 0.0, 1.0])
    turned = GovernedHeading(np.array([1.0, 0.0, 0.0]), 2.0 * np.cross(n, [1.0, 0.0, 0.0]))
    monkeypatch.setattr(HeadingGovernor, "update", lambda self, t, axis, dt: turned)
    command = controller.command(q, 0.0, False, DT)
    assert np.all(np.isfinite(command.joint_velocity))


def _polyline_with_arcs(pieces: list[np.ndarray]) -> ArcLengthPath:
    """A path on ``SURFACE`` through the (x, y) pieces joined end to end, tool axes on the
    normal."""
    xy = np.vstack([p[:-1] for p in pieces[:-1]] + [pieces[-1]])
    z = np.array([SURFACE.height(a, b) for a, b in xy])
    axes = -np.array([SURFACE.normal_up(a, b) for a, b in xy])
    return ArcLengthPath.from_points(np.column_stack([xy, z]), SPEED, tool_axes_world=axes)


def test_a_heading_behind_by_more_than_half_a_turn_turns_the_way_the_path_does():
    """A 3 mm U-turn to the left and, 10 mm later, a 3 mm quarter turn on to the left: at v_d
    the path turns three quarters of a turn in a few tenths of a second, far faster than the
    heading governor's limit, so the tool's heading falls behind by more than half a turn. It
    catches up the way the path turned, and the tool's heading about the (near vertical) tool
    axis stays within the range of the path's own heading; the shorter way round would leave
    it a whole turn off the path's winding at the end, which the programs placed the wrist for
    (``run_wrist_angles``; the cut-out sheet in docs/regions.md). Tolerance: the lag of the
    attitude loop (k_p) behind a reference turning at the governor's limit without the
    feedforward, which only shortens it."""
    r, ds, x0 = 0.003, 0.0005, SURFACE.x0  # [m]

    def line(p0, p1):
        f = np.linspace(0.0, 1.0, int(np.ceil(np.hypot(*np.subtract(p1, p0)) / ds)) + 1)
        return np.asarray(p0) + f[:, None] * np.subtract(p1, p0)

    def arc(cx, cy, a0, a1):
        a = np.linspace(a0, a1, int(np.ceil(abs(a1 - a0) * r / ds)) + 1)
        return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])

    path = _polyline_with_arcs([
        line((x0, 0.0), (x0, 0.02)), arc(x0 - r, 0.02, 0.0, np.pi),  # +y, left about to -y
        line((x0 - 2 * r, 0.02), (x0 - 2 * r, 0.01)), arc(x0 - r, 0.01, np.pi, 1.5 * np.pi),
        line((x0 - r, 0.01 - r), (x0 + 0.15, 0.01 - r))])  # on to the left: +x
    gains = ControllerGains()
    q0 = start_configuration(path, s=0.0)
    result = simulate(PathFollowingController(robot(), path, gains), q0, SURFACE,
                      path.duration_s + 0.5)
    assert result.done[-1]
    s = np.linspace(0.0, path.duration_s, 4000)
    tangent = np.array([path.unit_tangent(si) for si in s])
    path_heading = np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]))
    y = result.R_world_tool[:, :, 1]
    heading = np.unwrap(np.arctan2(y[:, 1], y[:, 0]))
    heading += path_heading[0] - heading[0]  # the start is on the path's tangent
    assert np.ptp(path_heading) > np.pi  # more than the half turn that tells the ways apart
    tolerance = gains.heading_rate_max_rad_s / gains.k_p1  # [rad]
    assert heading.min() >= path_heading.min() - tolerance
    assert heading.max() <= path_heading.max() + tolerance
    assert abs(heading[-1] - path_heading[-1]) <= tolerance
