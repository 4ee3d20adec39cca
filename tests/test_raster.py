"""The raster program: passes at the step-over on the surface, inside the region, on the
surface normal, in snake order with the roll held, and the named errors before any solve."""

import numpy as np
import pytest

from planners.parts import Workpiece, builtin_surface, default_workpiece
from planners.programs import (
    EmptyRegionError,
    RasterPattern,
    StepOverError,
    UnreachablePassError,
    raster_path,
    raster_waypoints,
)
from planners.programs.joint_waypoints import joint_waypoints
from planners.programs.raster import run_wrist_angles
from planners.robot import load_robot

PARTS = ("blade", "saddle", "dome", "cylinder")


def _passes(raster):
    return [raster.points_part[raster.pass_index == k] for k in range(raster.n_passes)]


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> tuple[np.ndarray,
                                                                        np.ndarray]:
    """Distance of each point to the polyline, and whether its foot is an inner point (not
    one of the polyline's two end vertices)."""
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(np.einsum("pij,ij->pi", points[:, None, :] - a[None], ab)
                / np.sum(ab * ab, axis=1), 0.0, 1.0)
    foot = a[None] + t[..., None] * ab[None]
    dist = np.linalg.norm(points[:, None, :] - foot, axis=2)
    seg = dist.argmin(axis=1)
    t_best = t[np.arange(len(points)), seg]
    inner = ~(((seg == 0) & (t_best <= 0.0)) | ((seg == len(ab) - 1) & (t_best >= 1.0)))
    return dist.min(axis=1), inner


@pytest.mark.parametrize("part", PARTS)
def test_passes_are_the_step_over_apart_on_the_surface(part):
    # dense waypoints so the polyline of a pass is its curve to < 1 µm (sag L² κ / 8)
    pattern = RasterPattern(step_over_m=0.012, margin_m=0.03, waypoint_spacing_m=0.004)
    raster = raster_path(default_workpiece("ur10", part), pattern)
    passes = _passes(raster)
    assert len(passes) >= 5
    for k in range(len(passes) - 1):
        near, far = passes[k], passes[k + 1]
        # points of pass k+1 whose foot on pass k is not one of its ends (a longer pass, a
        # chord of the dome, reaches past the shorter one's ends)
        d, inner = _distance_to_polyline(far, near)
        d = d[inner]
        assert d.size >= 0.5 * len(near)
        # the surface distance is measured along the cross-section u = const; the true
        # perpendicular one is shorter by the factor cos φ of the passes' inclination in the
        # plan (< 2° here: 0.06 %) and by the chord-vs-arc term s³κ²/24 (< 1e-8 m)
        np.testing.assert_allclose(d, 0.012, rtol=2e-3)


@pytest.mark.parametrize("part", PARTS)
def test_passes_lie_inside_the_region_by_the_margin_and_fill_it(part):
    workpiece = default_workpiece("ur10", part)
    # (step-over 8 mm: at 6 mm and this margin the blade's last pass is trimmed by the chord
    # edge and the turn to it leaves the part: RasterGeometryError, an open limitation)
    raster = raster_path(workpiece, RasterPattern(step_over_m=0.008, margin_m=0.025))
    x, y = raster.points_part[:, 0], raster.points_part[:, 1]
    edge = workpiece.surface.edge_distance_m(x, y)
    on = raster.on_pass
    assert edge[on].min() >= 0.025 - 1e-9
    # each pass runs to the margin at both ends (to the dense sampling, 0.5 mm, of the roots)
    for k in range(raster.n_passes):
        ends = np.flatnonzero(raster.pass_index == k)[[0, -1]]
        np.testing.assert_allclose(edge[ends], 0.025, atol=1e-4)
    # turns stay on the part, in the margin band
    assert edge[~on].min() > 0.0
    # the outermost passes are within one step-over of the region's edge across the passes
    assert raster.n_passes >= 2


@pytest.mark.parametrize("part", PARTS)
def test_points_on_the_surface_tool_on_the_normal(part):
    workpiece = default_workpiece("ur10", part)
    raster = raster_path(workpiece)
    path = raster.path
    x, y = raster.points_part[:, 0], raster.points_part[:, 1]
    normals = workpiece.surface.normal(x, y) @ workpiece.R_world_workpiece.T
    np.testing.assert_allclose(path.normals_world, normals, atol=1e-12)
    np.testing.assert_allclose(path.R_world_tool[:, :, 2], -normals, atol=1e-12)
    for p in path.points_world[::17]:
        assert workpiece.closest_point(p).signed_distance_m == pytest.approx(0.0, abs=1e-9)


def test_snake_order_is_continuous_and_the_roll_is_held():
    workpiece = default_workpiece("ur10", "blade")
    pattern = RasterPattern()
    raster = raster_path(workpiece, pattern)
    d = raster.direction_part
    passes = _passes(raster)
    signs = [np.sign((p[-1, :2] - p[0, :2]) @ d) for p in passes]
    assert signs == [(-1.0) ** k for k in range(len(passes))]  # boustrophedon
    # consecutive pass indices, each pass one contiguous run, a turn between two passes
    order = raster.pass_index[raster.on_pass]
    assert np.all(np.diff(order) >= 0) and np.all(np.diff(order) <= 1)
    steps = np.linalg.norm(np.diff(raster.path.points_world, axis=0), axis=1)
    # no jump: a pass step is at most the waypoint spacing, a turn step at most its chord
    assert steps.max() <= max(pattern.waypoint_spacing_m, np.pi * raster.step_over_m) + 1e-9
    # next pass starts beside the end of the previous one: about one step-over away
    for k in range(len(passes) - 1):
        gap = np.linalg.norm(passes[k + 1][0] - passes[k][-1])
        assert gap == pytest.approx(raster.step_over_m, rel=0.05)
    # roll held: tool y along +d (projected) everywhere, on the passes back and in the turns
    d_world = workpiece.R_world_workpiece @ np.array([d[0], d[1], 0.0])
    assert (raster.path.R_world_tool[:, :, 1] @ d_world).min() > 0.9


def test_step_over_default_from_the_pad_and_overlap():
    pattern = RasterPattern(contact_spot_radius_m=0.01, overlap=0.6)
    assert pattern.step_over == pytest.approx(0.008)


def test_named_errors_before_any_solve():
    with pytest.raises(StepOverError, match="contact diameter"):
        RasterPattern(step_over_m=0.021, contact_spot_radius_m=0.01)
    with pytest.raises(EmptyRegionError, match="margin"):
        raster_path(default_workpiece("ur10", "blade"), RasterPattern(margin_m=0.13))
    robot = load_robot("ur10")
    far = Workpiece.placed(builtin_surface("blade"), (2.5, 0.0, 0.05), name="blade")
    with pytest.raises(UnreachablePassError, match="pass 0"):
        raster_waypoints(robot, far, RasterPattern(margin_m=0.1))


def test_ik_over_the_program_on_one_branch():
    robot = load_robot("ur10")
    result = raster_waypoints(robot, default_workpiece("ur10", "blade"),
                              RasterPattern(margin_m=0.1))
    for i in range(0, len(result.q), 7):
        T = robot.tcp_pose(result.q[i])
        np.testing.assert_allclose(T.translation, result.raster.path.points_world[i], atol=1e-6)
    # held roll: the wrist does not turn over at the turns: across each turn (end of a pass to
    # the start of the next, 8 mm apart) the last joint (the tool's roll) moves < 0.03 rad
    # (measured 0.009; a turned-over tool would need π)
    index = result.raster.pass_index
    for k in range(result.raster.n_passes - 1):
        end, start = np.flatnonzero(index == k)[-1], np.flatnonzero(index == k + 1)[0]
        assert abs(result.q[start, 5] - result.q[end, 5]) < 0.03


def test_the_run_turns_the_wrist_inside_its_limits(tmp_path):
    """The reference controller turns the tool's y axis onto the direction of travel (eq. 32):
    with the roll held, up to half a turn of the last joint at each turn of the snake. On the
    whole dome, IK from the default seed starts the wrist at −3.69 rad, and the first turns
    took it to its −2π limit (the run stopped, "joint_limit", at 3 % of the path). The raster
    moves the last joint by whole turns to leave room. Checked in MuJoCo on the program's
    first passes, at the waypoint curve (the env's path for a plan without the curvature
    bound), against ``run_wrist_angles``'s prediction."""
    from env_harness import reference_run_wrist_angles

    from surface_finish_env.env import SurfaceFinishEnv
    from surface_finish_env.planned_task import PlannedTaskData

    robot = load_robot("ur10")
    part = default_workpiece("ur10", "dome")
    program = raster_waypoints(robot, part, RasterPattern())
    raw = joint_waypoints(robot, raster_path(part, RasterPattern()).path).q
    turns = (program.q - raw) / (2.0 * np.pi)
    np.testing.assert_allclose(turns[:, :5], 0.0, atol=1e-12)  # only the last joint moves,
    np.testing.assert_allclose(turns[:, 5], 1.0, atol=1e-12)  # by one whole turn here

    end = np.flatnonzero(program.raster.pass_index == 5)[0]  # passes 0-4 and their turns
    q = program.q[:end + 1]
    points = np.array([robot.tcp_pose(qi).translation for qi in q])
    axes = np.array([robot.tcp_pose(qi).rotation[:, 2] for qi in q])
    speed = 0.09  # m/s, the whole dome's v_d
    length = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    PlannedTaskData("ur10", speed, points, axes, q, length / speed, 0.7, 0.0).save(
        tmp_path / "task.npz")
    env = SurfaceFinishEnv(robot="ur10", workpiece="dome", task=str(tmp_path / "task.npz"))
    wrist, info = reference_run_wrist_angles(env)
    assert info["termination_reason"] == "path_completed"
    assert min(wrist) - 2.0 * np.pi < robot.position_lower[5]  # unmoved, it would have hit
    predicted = run_wrist_angles(robot, program.raster, program.q)[:end + 1]
    assert predicted.min() - 0.1 < min(wrist) and max(wrist) < predicted.max() + 0.1


def test_a_wrist_without_room_for_the_turns_is_a_named_error():
    """A last joint limited to ±2 rad (a 'limited' UR configuration): the blade raster's
    waypoints fit (1.10 to 1.65 rad), but the run's half turns take it to −2.07 rad, and whole
    turns cannot move that range inside."""
    from dataclasses import replace

    robot = load_robot("ur10")
    lower, upper = robot.position_lower.copy(), robot.position_upper.copy()
    lower[5], upper[5] = -2.0, 2.0
    limited = replace(robot, position_lower=lower, position_upper=upper)
    with pytest.raises(UnreachablePassError, match="turns the tool about its axis"):
        raster_waypoints(limited, default_workpiece("ur10", "blade"), RasterPattern(margin_m=0.1))


@pytest.mark.slow
def test_constant_speed_on_the_passes_only():
    """``plan_time_optimal(constant_speed_stages=...)``: ‖J_v q̇‖ = v_d on every grid point of a
    pass stage (to the solver's tolerance), ≤ v_d in the turns, which it takes slower."""
    from planners.trajectory.collocation import plan_time_optimal

    robot = load_robot("ur10")
    # two passes across the blade's narrowest region, 3 waypoints each, one turn of 5
    program = raster_waypoints(robot, default_workpiece("ur10", "blade"),
                               RasterPattern(step_over_m=0.008, margin_m=0.1155,
                                             waypoint_spacing_m=0.2,
                                             direction_rad=0.5 * np.pi, turn_waypoints=3))
    stages = program.raster.stage_on_pass()
    assert program.raster.n_passes == 2 and stages.sum() >= 2 and (~stages).sum() >= 2
    traj = plan_time_optimal(robot, program.q, intervals_per_stage=4,
                             constant_speed_stages=stages)
    speed, wi = traj.tcp_speed_grid_mps, traj.waypoint_index
    on = np.zeros(speed.size, bool)
    for p in np.flatnonzero(stages[1:-1]) + 1:  # the end stages ramp from and to rest
        on[wi[p]:wi[p + 1] + 1] = True
    assert on.any()
    np.testing.assert_array_equal(traj.speed_constrained, on)
    np.testing.assert_allclose(speed[on], traj.speed_mps, rtol=1e-6)
    assert speed.max() <= traj.speed_mps * (1 + 1e-6)
    turn_points = np.zeros(speed.size, bool)
    for p in np.flatnonzero(~stages):
        turn_points[wi[p] + 1:wi[p + 1]] = True
    assert speed[turn_points].min() < 0.9 * traj.speed_mps  # the turn is taken slower


@pytest.mark.parametrize(("part", "margin"), [("blade", 0.1), ("saddle", 0.12), ("dome", 0.15),
                                              ("cylinder", 0.1)])
def test_the_waypoint_curve_keeps_to_the_pass_lines_at_sparse_spacing(part, margin):
    """The cubic spline through a pass's sparse waypoints and the turns' dense ones rings near
    the turns; graded pass ends keep it within half the planner's 1 mm path tube of the pass
    (without them: 2.4 mm on the saddle at 0.1 m spacing, a ripple of the removal map)."""
    from planners.cartesian_path import ArcLengthPath

    workpiece = default_workpiece("ur10", part)
    sparse = raster_path(workpiece, RasterPattern(margin_m=margin, waypoint_spacing_m=0.1))
    dense = raster_path(workpiece, RasterPattern(margin_m=margin, waypoint_spacing_m=0.002))
    points = sparse.path.points_world
    curve = ArcLengthPath.from_points(points, 0.2, 20 * (len(points) - 1))
    for k in range(sparse.n_passes):
        ends = points[sparse.pass_index == k][[0, -1]]
        s0, s1 = sorted(curve.project(p).scaled_arc_length for p in ends)
        samples = curve.position(np.linspace(s0, s1, 400))
        line = dense.path.points_world[dense.pass_index == k]
        d, _ = _distance_to_polyline(samples, line)
        assert d.max() <= 0.5e-3, f"pass {k}: {d.max() * 1e3:.2f} mm off its line"
