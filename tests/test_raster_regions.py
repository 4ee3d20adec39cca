"""The raster on the regions parts have: any margin and direction where a pass fits builds a
program (turns shaped or pass ends moved inward instead of failing), a scan's small gaps are
finished over and its larger ones are holes, and a region with a hole is covered by cells of
passes joined on the part, never touching down in the hole."""

from __future__ import annotations

import numpy as np
import pytest
from parts_sources import grid_mesh, noisy_scan
from scipy.spatial import cKDTree

from planners.parts import SaddlePanel, default_workpiece, load_workpiece
from planners.parts.footprint import GridFootprint
from planners.programs import (
    EmptyRegionError,
    RasterError,
    RasterPattern,
    UnreachablePassError,
    raster_path,
    raster_waypoints,
)
from planners.programs.raster import TRACKING_ALLOWANCE_M
from planners.robot import ToolSpec, load_robot

SPOT = 0.01  # the default contact spot radius a [m]
HOLE = (0.01, -0.005, 0.03, 0.02)  # sheet cut-out: centre x, y, half sizes [m] (60 x 40 mm)


@pytest.fixture(scope="module")
def parts(tmp_path_factory):
    """The built-in parts, a saddle panel as a closed STL solid and a noisy scan of a saddle
    with a small occluded spot, each at its default UR10 placement."""
    root = tmp_path_factory.mktemp("regions")
    out = {name: default_workpiece("ur10", name) for name in ("blade", "saddle", "dome",
                                                                "cylinder")}
    panel = SaddlePanel(width_m=0.24, length_m=0.3)
    grid_mesh(panel, (49, 61), solid=True, base_z_m=-0.02).export(root / "panel.stl")
    out["panel.stl"] = load_workpiece(root / "panel.stl")
    np.savetxt(root / "scan.xyz", _scan(0.011))
    out["scan.xyz"] = load_workpiece(root / "scan.xyz")
    return out


def _scan(hole_radius_m: float) -> np.ndarray:
    part = SaddlePanel(width_m=0.2, length_m=0.24)
    return noisy_scan(part, np.random.default_rng(1), hole=(0.02, -0.01, hole_radius_m))


def _sheet(path) -> None:
    """A gently curved 0.3 x 0.24 m sheet as a height grid (2 mm cells) with the rectangular
    cut-out ``HOLE`` as NaN (40 mm across: wider than the grid loader fills)."""
    x, y = np.arange(-0.15, 0.1501, 0.002), np.arange(-0.12, 0.1201, 0.002)
    X, Y = np.meshgrid(x, y)
    z = 0.05 - (X**2 + Y**2) / 2.0
    z[_in_hole(X, Y, 0.0)] = np.nan
    np.savez(path, x=x, y=y, z=z)


def _in_hole(x, y, grow_m: float) -> np.ndarray:
    cx, cy, hx, hy = HOLE
    return (np.abs(x - cx) <= hx + grow_m) & (np.abs(y - cy) <= hy + grow_m)


def _hole_distance(x, y) -> np.ndarray:
    """Plan distance [m] to the cut-out (0 inside it)."""
    cx, cy, hx, hy = HOLE
    return np.hypot(np.maximum(np.abs(x - cx) - hx, 0.0), np.maximum(np.abs(y - cy) - hy, 0.0))


def _check_program(workpiece, raster, margin: float) -> None:
    """Pass points in the region by the margin (a dip to half of it where the sampled edge is
    ragged), turns and joins on the part, every stage off the passes flagged so."""
    x, y = raster.points_part[:, 0], raster.points_part[:, 1]
    edge = workpiece.surface.edge_distance_m(x, y)
    on = raster.on_pass
    assert edge[on].min() >= 0.5 * margin - 1e-6  # roots: linear in a bilinear field
    assert edge.min() >= -1e-6
    stages = raster.stage_on_pass()
    assert not stages[raster.in_join[1:] | raster.in_join[:-1]].any()
    assert raster.end_trims_m.shape == (raster.n_passes, 2)


QUICK = [("blade", 0.0, 0.012, None), ("saddle", 0.005, 0.02, 0.25 * np.pi),
         ("dome", 0.015, 0.006, 0.0), ("cylinder", 0.03, 0.012, 0.5 * np.pi),
         ("panel.stl", 0.015, 0.006, None), ("panel.stl", 0.03, 0.006, 0.25 * np.pi),
         ("scan.xyz", 0.02, 0.012, 0.25 * np.pi), ("scan.xyz", 0.0, 0.006, None)]


@pytest.mark.parametrize(("part", "margin", "step", "direction"), QUICK)
def test_a_valid_region_always_gets_a_raster(parts, part, margin, step, direction):
    """A sample of the sweep (the slow test below runs all of it): margins down to 0 (every
    turn must then move the pass ends inward), step-overs up to the contact diameter,
    oblique directions, on closed forms, a meshed solid and a scan."""
    workpiece = parts[part]
    pattern = RasterPattern(margin_m=margin, step_over_m=step, direction_rad=direction)
    raster = raster_path(workpiece, pattern)
    _check_program(workpiece, raster, margin)
    if margin == 0.0:  # a turn beyond the pass end would leave the part: the ends move in
        assert raster.end_trims_m.max() >= 0.5 * step - 1e-9


@pytest.mark.parametrize("part", ["saddle", "panel.stl", "scan.xyz"])
def test_the_sampled_programs_are_reachable(parts, part):
    pattern = RasterPattern(margin_m=0.015, step_over_m=0.02, direction_rad=0.25 * np.pi)
    result = raster_waypoints(load_robot("ur10"), parts[part], pattern)
    robot = load_robot("ur10")
    for i in range(0, len(result.q), 23):
        np.testing.assert_allclose(robot.tcp_pose(result.q[i]).translation,
                                   result.raster.path.points_world[i], atol=1e-6)


SWEEP_MARGINS = (0.0, 0.005, 0.015, 0.02, 0.03, 0.045, 0.06)
SWEEP_STEPS = (0.006, 0.02)
SWEEP_DIRECTIONS = (None, 0.0, 0.25 * np.pi, 0.5 * np.pi)


@pytest.mark.slow
def test_the_sweep_builds_every_program(parts):
    """Seven margins 0-60 mm, step-overs 6 and 20 mm, four directions, each part, IK on every
    program: no geometry error (``RasterGeometryError``) anywhere; an unreachable program
    (``UnreachablePassError``) is counted apart. Prints programs built / tried per part
    (docs/regions.md)."""
    robot = load_robot("ur10")
    for name, workpiece in parts.items():
        built = unreachable = tried = 0
        for margin in SWEEP_MARGINS:
            for step in SWEEP_STEPS:
                for direction in SWEEP_DIRECTIONS:
                    tried += 1
                    pattern = RasterPattern(margin_m=margin, step_over_m=step,
                                            direction_rad=direction)
                    try:
                        result = raster_waypoints(robot, workpiece, pattern)
                    except UnreachablePassError:
                        unreachable += 1
                        continue
                    _check_program(workpiece, result.raster, margin)
                    built += 1
        print(f"{name}: {built} / {tried} programs built, {unreachable} unreachable")
        assert built + unreachable == tried


def test_an_empty_region_is_still_a_named_error(parts):
    with pytest.raises(EmptyRegionError):
        raster_path(parts["panel.stl"], RasterPattern(margin_m=0.2))


# ------------------------------------------------------------------ scan gaps


def _dense_passes(raster) -> tuple[np.ndarray, np.ndarray]:
    """The passes' polylines in the surface frame's plan, 0.5 mm samples (M, 2), and the pass
    of each sample."""
    dense, index = [], []
    for k in range(raster.n_passes):
        line = raster.points_part[raster.pass_index == k, :2]
        for p, q in zip(line[:-1], line[1:], strict=True):
            count = max(2, int(np.ceil(np.linalg.norm(q - p) / 5e-4)) + 1)
            t = np.linspace(0.0, 1.0, count)[:, None]
            dense.append(p + t * (q - p))
            index.append(np.full(count, k))
    return np.vstack(dense), np.concatenate(index)


def _crosses(raster, gap) -> bool:
    """Whether a pass line runs through the middle of ``gap`` (within a third of its size)."""
    dense, _ = _dense_passes(raster)
    return bool((np.hypot(dense[:, 0] - gap.centre_m[0], dense[:, 1] - gap.centre_m[1])
                 <= gap.diameter_m / 3.0).any())


def _gap_points(raster, gap, grow_m: float) -> np.ndarray:
    p = raster.points_part[:, :2]
    return np.hypot(p[:, 0] - gap.centre_m[0], p[:, 1] - gap.centre_m[1]) \
        <= 0.5 * gap.diameter_m + grow_m


def test_a_gap_smaller_than_the_contact_spot_is_finished_over(parts):
    workpiece = parts["scan.xyz"]
    raster = raster_path(workpiece, RasterPattern())
    (gap,) = raster.gaps
    assert gap.finished_over and 0.0 < gap.diameter_m <= 2 * SPOT
    assert raster.filled_gaps == (gap,) and raster.gap_holes == ()
    assert _crosses(raster, gap)  # passes run across it


def test_a_larger_gap_is_a_hole_unless_filled(tmp_path):
    np.savetxt(tmp_path / "scan.xyz", _scan(0.014))
    workpiece = load_workpiece(tmp_path / "scan.xyz")
    margin = 0.02
    raster = raster_path(workpiece, RasterPattern(margin_m=margin))
    (gap,) = raster.gaps
    assert not gap.finished_over and gap.diameter_m > 2 * SPOT
    assert raster.gap_holes == (gap,) and raster.filled_gaps == ()
    # no point of the program within the gap and its clearance (passes: the margin)
    assert not _gap_points(raster, gap, RasterPattern(margin_m=margin).hole_clearance
                           - 1e-3).any()
    assert not _gap_points(raster, gap, margin - 1e-3)[raster.on_pass].any()
    assert raster.n_cells > 1
    # the user says it is part of the surface: the passes run over it
    filled = raster_path(workpiece, RasterPattern(margin_m=margin, fill_gaps=True))
    assert filled.filled_gaps[0].diameter_m == gap.diameter_m
    assert not _crosses(raster, gap) and _crosses(filled, gap)
    # or a gap size that takes it in
    wider = raster_path(workpiece, RasterPattern(margin_m=margin, gap_size_m=0.03))
    assert wider.filled_gaps and _crosses(wider, gap)


def test_gap_size_is_checked():
    with pytest.raises(ValueError, match="gap_size_m"):
        RasterPattern(gap_size_m=-0.01)
    assert RasterPattern(contact_spot_radius_m=0.012).gap_size == pytest.approx(0.024)


# ------------------------------------------------------------------ a region with a hole


@pytest.fixture(scope="module")
def sheet(tmp_path_factory):
    path = tmp_path_factory.mktemp("sheet") / "sheet.npz"
    _sheet(path)
    return load_workpiece(path)


def _coverage(workpiece, raster, margin: float, band_m: float | None = None) -> float:
    """Share of the region (1 mm samples at least ``margin`` inside the footprint's edge,
    the hole's included; with ``band_m``, only those within it of the hole's margin) within
    the contact spot's radius of a pass line (the passes' polylines, 0.5 mm samples)."""
    tree = cKDTree(_dense_passes(raster)[0])
    x0, x1, y0, y1 = workpiece.surface.bounds_m
    X, Y = np.meshgrid(np.arange(x0, x1, 1e-3), np.arange(y0, y1, 1e-3))
    region = workpiece.surface.edge_distance_m(X, Y) >= margin
    if band_m is not None:
        region &= _in_hole(X, Y, margin + band_m)
    distance, _ = tree.query(np.column_stack([X[region], Y[region]]))
    return float(np.mean(distance <= SPOT))


@pytest.mark.parametrize("direction", [None, 0.5 * np.pi, 0.25 * np.pi])
def test_a_sheet_with_a_cut_out_is_covered_around_it(sheet, direction):
    margin = 0.02
    pattern = RasterPattern(margin_m=margin, direction_rad=direction)
    raster = raster_path(sheet, pattern)
    x, y = raster.points_part[:, 0], raster.points_part[:, 1]
    # the pad never reaches into the cut-out: every point its radius and the tracking
    # allowance from the NaN nodes (the hole's edge taken at the part's last nodes, farther)
    assert _hole_distance(x, y).min() >= pattern.pad_radius_m + pattern.tracking_allowance_m
    assert raster.n_cells > 1 and raster.in_join.any()  # passes split at the hole, joined
    assert _coverage(sheet, raster, margin) >= 0.95
    assert _coverage(sheet, raster, margin, band_m=0.03) >= 0.95
    _check_program(sheet, raster, margin)
    # the joins are the program's, off the passes: the planner takes them at its own speed
    stages = raster.stage_on_pass()
    join_stages = raster.in_join[1:] | raster.in_join[:-1]
    assert join_stages.any() and not stages[join_stages].any()
    # no pass line runs across the hole: all keep the margin from it
    dense, _ = _dense_passes(raster)
    assert _hole_distance(dense[:, 0], dense[:, 1]).min() >= margin - 1e-3


def test_the_sheet_program_is_reachable(sheet):
    robot = load_robot("ur10")
    result = raster_waypoints(robot, sheet, RasterPattern(margin_m=0.02))
    assert result.raster.n_cells > 1
    assert np.all(result.q >= robot.position_lower) and np.all(result.q <= robot.position_upper)
    for i in np.flatnonzero(result.raster.in_join):
        np.testing.assert_allclose(robot.tcp_pose(result.q[i]).translation,
                                   result.raster.path.points_world[i], atol=1e-6)


def test_a_hole_in_the_footprint_is_a_region_edge(sheet):
    """The cut-out is a hole of the loaded footprint (no fill: wider than the loader's
    limit), so the margin holds around it as around the outline."""
    surface = sheet.surface
    cx, cy = HOLE[:2]
    assert surface.edge_distance_m(np.array([cx]), np.array([cy]))[0] < 0.0
    footprint = GridFootprint(surface.x_m, surface.y_m, surface.footprint)
    assert footprint.edge_distance_m(np.array([cx]), np.array([cy]))[0] < 0.0


def test_raster_errors_stay_named():
    assert issubclass(EmptyRegionError, RasterError)


# ------------------------------------------------------------------ the cut-out sheet as a mesh


def _bench_cutout():
    """``benchmarks/bench_cutout_part.py`` (not a package: loaded by its path)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_cutout_part.py"
    spec = importlib.util.spec_from_file_location("bench_cutout_part", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_cut_out_mesh_program_winds_within_the_wrist(tmp_path):
    """The benchmark's open STL sheet with its 60 x 40 mm cut-out, finish's default pattern:
    four cells joined (the greedy order wound the heading 9.9 rad, more than the last joint
    takes); the cells are ordered and entered so that the run's heading (the reference
    controller turns tool y onto the travel, eq. 32) keeps within the last joint's limits,
    at any phase of the wrist: the program is reachable with no planning or simulation."""
    from planners.programs.raster import _WINDING_BUDGET_RAD, path_heading, run_wrist_angles

    bench = _bench_cutout()
    workpiece = load_workpiece(bench.write_mesh(tmp_path / "cutout_sheet.stl"))
    robot = load_robot("ur10")
    result = raster_waypoints(robot, workpiece, RasterPattern())
    raster = result.raster
    assert raster.n_cells == 4 and raster.in_join.any()
    assert np.all(result.q >= robot.position_lower) and np.all(result.q <= robot.position_upper)
    for i in range(0, len(result.q), 17):
        np.testing.assert_allclose(robot.tcp_pose(result.q[i]).translation,
                                   raster.path.points_world[i], atol=1e-6)
    run = run_wrist_angles(robot, raster, result.q)
    lower, upper = robot.position_lower[-1], robot.position_upper[-1]
    assert run.min() >= lower + 0.1 and run.max() <= upper - 0.1
    # the winding fits the last joint whatever the wrist's phase: ≤ 4π − 0.2 − 2π rad
    assert run.max() - run.min() <= (upper - lower) - 0.2 - 2.0 * np.pi
    heading = path_heading(raster.path)
    assert heading.max() - heading.min() < _WINDING_BUDGET_RAD + 0.5
    _check_program(workpiece, raster, RasterPattern().margin_m)
    # the pad never reaches into the cut-out: every point, turns and joins included, at
    # least its radius and the tracking allowance from it
    x, y = raster.points_part[:, 0], raster.points_part[:, 1]
    assert bench.hole_distance(x, y).min() >= bench.PAD_RADIUS_M + TRACKING_ALLOWANCE_M


@pytest.fixture(scope="module")
def cut_out_mesh(tmp_path_factory):
    path = tmp_path_factory.mktemp("cutout") / "cutout_sheet.stl"
    return load_workpiece(_bench_cutout().write_mesh(path))


@pytest.mark.parametrize(("direction", "turn"), [(None, "semicircle"), (0.5 * np.pi, "u"),
                                                 (0.25 * np.pi, "semicircle")])
def test_every_point_keeps_the_pad_and_the_allowance_off_the_cut_out(cut_out_mesh, direction,
                                                                    turn):
    """The benchmark's open STL sheet, finish's margin: every program point (passes, turns,
    joins) lies at least the pad's radius plus the tracking allowance from the cut-out (its
    true rectangle, not the footprint's nodes), so the tool's path tolerance does not take
    the pad over its edge. The waypoint curve through them (the env's path) keeps it too, less
    the sagitta of the turns' waypoint spacing on their radius (half a step-over): the most a
    curve through points on an arc comes inside it."""
    from planners.trajectory import waypoint_curve

    bench = _bench_cutout()
    pattern = RasterPattern(direction_rad=direction, turn=turn)
    assert pattern.pad_radius_m == bench.PAD_RADIUS_M == ToolSpec().pad_radius_m
    keep = pattern.pad_radius_m + pattern.tracking_allowance_m
    assert pattern.hole_clearance == keep  # the default margin leaves room for it
    raster = raster_path(cut_out_mesh, pattern)
    assert raster.n_cells > 1 and raster.in_join.any()
    x, y = raster.points_part[:, 0], raster.points_part[:, 1]
    assert bench.hole_distance(x, y).min() >= keep
    turn_points = ~raster.on_pass & ~raster.in_join
    steps = np.hypot(*np.diff(raster.points_part[:, :2], axis=0).T)
    spacing = steps[turn_points[1:] & turn_points[:-1]].max()
    sagitta = spacing**2 / (8.0 * 0.5 * raster.step_over_m)
    curve = waypoint_curve(raster.path.points_world)
    local = cut_out_mesh.to_local(curve(np.linspace(0.0, curve.x[-1], 100_000)))
    assert bench.hole_distance(local[:, 0], local[:, 1]).min() >= keep - sagitta


def test_the_hole_clearance_is_the_pad_and_the_planners_path_tolerance():
    """The allowance is the planners' path tolerance (one bound on the tool's distance from
    the program), and the clearance never exceeds the margin the passes keep."""
    import inspect

    from planners.trajectory.collocation import plan_time_optimal

    tolerance = inspect.signature(plan_time_optimal).parameters["path_tolerance_m"].default
    assert TRACKING_ALLOWANCE_M == tolerance
    pattern = RasterPattern()
    assert pattern.tracking_allowance_m == TRACKING_ALLOWANCE_M
    assert pattern.hole_clearance == pytest.approx(ToolSpec().pad_radius_m + tolerance)
    assert RasterPattern(margin_m=0.01).hole_clearance == 0.01
    assert RasterPattern(margin_m=0.05, pad_radius_m=0.02,
                         tracking_allowance_m=0.0).hole_clearance == 0.02
    for name in ("pad_radius_m", "tracking_allowance_m"):
        with pytest.raises(ValueError, match=name):
            RasterPattern(**{name: -1e-3})


def test_the_cut_out_run_turns_the_wrist_the_way_the_program_winds(tmp_path):
    """The reference controller in the env on the cut-out sheet's program, on its waypoint
    curve (the env's path for a plan without the curvature bound), through the first cell,
    the first join and the second cell's first passes, at about the v_d the planner gives it
    (docs/regions.md). The first cell's passes are short and their U-turns come faster than
    the heading governor turns the tool, so at the join the heading is behind by more than
    half a turn. The run then stopped at the last joint's −2π limit ("joint_limit"): the
    governor caught up the shorter way round, a whole turn off the winding the program placed
    the wrist for. Now the run completes and the last joint stays within the range
    ``run_wrist_angles`` predicts. Tolerance: the lag of the attitude loop (k_p) behind a
    reference turning at the governor's limit, without the feedforward that shortens it."""
    from env_harness import reference_run_wrist_angles

    from planners.controller import ControllerGains
    from planners.programs.raster import run_wrist_angles
    from surface_finish_env.env import SurfaceFinishEnv
    from surface_finish_env.planned_task import PlannedTaskData

    workpiece = load_workpiece(_bench_cutout().write_mesh(tmp_path / "cutout_sheet.stl"))
    robot = load_robot("ur10")
    program = raster_waypoints(robot, workpiece, RasterPattern())
    raster = program.raster
    first_join = np.flatnonzero(raster.in_join)[0]
    after = raster.pass_index[first_join:]
    end = first_join + np.flatnonzero(after >= after[after >= 0][0] + 2)[0]  # 2 passes on
    q = program.q[:end + 1]
    points = np.array([robot.tcp_pose(qi).translation for qi in q])
    axes = np.array([robot.tcp_pose(qi).rotation[:, 2] for qi in q])
    speed = 0.115  # [m/s]
    length = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    task = PlannedTaskData("ur10", speed, points, axes, q, length / speed, 0.7, 0.0)
    env = SurfaceFinishEnv(robot="ur10", task=task.task(workpiece=workpiece))
    wrist, info = reference_run_wrist_angles(env)
    assert info["termination_reason"] == "path_completed"
    gains = ControllerGains()
    tolerance = gains.heading_rate_max_rad_s / gains.k_p1  # [rad]
    predicted = run_wrist_angles(robot, raster, program.q)[:end + 1]
    assert predicted.min() - tolerance <= min(wrist)
    assert max(wrist) <= predicted.max() + tolerance
