"""A program planned in pieces (``planners.trajectory.pieces``) against the single problem.

The joined trajectory must be a feasible point of the single problem over the whole program
(every waypoint passed, one v_d on every pass stage, the whole program's waypoint curve and
eq. 7 held, the limits), with the tool at rest at the split waypoints. Tolerances: IPOPT's
1e-8 on scaled constraints; the pieces agree on v_d within ``_SPEED_RTOL``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from planners.cartesian_path import piece_arc_lengths
from planners.errors import PlanningError
from planners.parts import default_workpiece
from planners.programs import RasterPattern, raster_waypoints
from planners.robot import load_robot
from planners.trajectory import waypoint_curve
from planners.trajectory.collocation import plan_time_optimal
from planners.trajectory.pieces import (
    _SPEED_RTOL,
    ProgramPieces,
    plan_program_in_pieces,
    split_at_turns,
)

N_INTERVALS = 4


def test_split_at_the_middle_of_each_turn_between_passes():
    flags = np.array([1] * 10 + [0] * 4 + [1] * 10 + [0] * 3 + [1] * 10 + [0] * 2, dtype=bool)
    pieces = split_at_turns(flags, min_stages=5)
    # turns at stages 10..13 (split at waypoint 12) and 24..26 (waypoint 25); the trailing
    # free run is no turn between passes
    np.testing.assert_array_equal(pieces.bounds, [0, 12, 25, 39])
    assert pieces.n_pieces == 3
    # a piece shorter than min_stages is not split off
    np.testing.assert_array_equal(split_at_turns(flags, min_stages=14).bounds, [0, 25, 39])
    # a one-stage turn has no waypoint inside it
    single = np.array([1] * 10 + [0] + [1] * 10, dtype=bool)
    np.testing.assert_array_equal(split_at_turns(single, min_stages=2).bounds, [0, 21])


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur10")


@pytest.fixture(scope="module")
def program(robot):
    """Two passes of 10 stages across the blade's narrowest region, one turn of 4 stages."""
    pattern = RasterPattern(step_over_m=0.008, margin_m=0.1155, waypoint_spacing_m=0.05,
                            direction_rad=0.5 * np.pi, turn_waypoints=3)
    return raster_waypoints(robot, default_workpiece("ur10", "blade"), pattern)


@pytest.fixture(scope="module")
def planned(robot, program):
    flags = program.raster.stage_on_pass()
    pieces = split_at_turns(flags, min_stages=4)
    assert pieces.n_pieces == 2
    joined = plan_program_in_pieces(robot, program.q, flags, pieces=pieces, workers=1,
                                    intervals_per_stage=N_INTERVALS, between_knots=False)
    single = plan_time_optimal(robot, program.q, intervals_per_stage=N_INTERVALS,
                               constant_speed_stages=flags, between_knots=False)
    return joined, single, pieces, flags


def test_pieces_join_into_a_feasible_point_of_the_single_problem(robot, program, planned):
    joined, _, pieces, flags = planned
    assert joined.stats.success and joined.stats.solves >= 2
    _assert_feasible_point(robot, program, joined, pieces, flags)


def _assert_feasible_point(robot, program, joined, pieces, flags):
    """The joined plan against the single problem's constraints, independently (Pinocchio)."""
    # every waypoint at its grid node, rest at both ends and at the split waypoint
    np.testing.assert_allclose(joined.q_grid[joined.waypoint_index], program.q, atol=1e-8)
    for w in pieces.bounds:
        node = joined.waypoint_index[w]
        np.testing.assert_allclose(joined.qd_grid[node], 0.0, atol=1e-10)
        np.testing.assert_allclose(joined.qdd_grid[node], 0.0, atol=1e-10)
    assert np.all(np.diff(joined.t_grid) > 0)
    # one v_d on every pass stage (end stages ramp), ≤ v_d elsewhere: an independent
    # Pinocchio tool speed at the grid points
    data = robot.new_data()
    speed = np.array([np.linalg.norm(robot.tcp_jacobian_world(q, data)[:3] @ qd)
                      for q, qd in zip(joined.q_grid, joined.qd_grid, strict=True)])
    on = joined.speed_constrained
    assert on.sum() > 0
    np.testing.assert_allclose(speed[on], joined.speed_mps, rtol=_SPEED_RTOL + 1e-6)
    assert speed.max() <= joined.speed_mps * (1 + _SPEED_RTOL + 1e-6)
    # eq. 7 against the whole program's waypoint curve: l_p = v_d n_p Δt_p on pass stages
    curve = waypoint_curve(np.array([robot.tcp_pose(q).translation for q in program.q]))
    lengths = piece_arc_lengths(curve)
    steady = np.flatnonzero(flags)[1:-1]
    np.testing.assert_allclose(joined.speed_mps * N_INTERVALS * joined.stage_dt_s[steady],
                               lengths[steady], rtol=_SPEED_RTOL + 1e-6)
    # the path tolerance (1 mm at grid points and midpoints) against that curve, and the limits
    from planners.trajectory import distance_to_curve

    tcp = np.array([robot.tcp_pose(q).translation
                    for q in np.vstack([joined.q_grid, joined.q_mid])])
    assert distance_to_curve(curve, tcp).max() <= 1e-3 * (1 + 1e-6)
    tau = np.array([pin.rnea(robot.model, data, *x)
                    for x in zip(joined.q_grid, joined.qd_grid, joined.qdd_grid, strict=True)])
    assert np.all(np.abs(tau) <= 0.7 * robot.effort_limits * (1 + 1e-7))
    assert np.all(np.abs(joined.qdd_grid) <= robot.acceleration_limits * (1 + 1e-8))


def test_pieces_against_the_single_problem(planned):
    """The single problem's IPOPT solution is a local optimum: on this program the joined
    pieces reach a higher v_d (measured: 0.2756 against 0.2270 m/s). What must hold: both
    pass the same waypoints, and the pieces' stop at the split costs turn time only."""
    joined, single, pieces, flags = planned
    assert single.stats.success
    np.testing.assert_allclose(joined.q_grid[joined.waypoint_index],
                               single.q_grid[single.waypoint_index], atol=1e-8)
    assert joined.speed_mps >= 0.95 * single.speed_mps
    pass_time = np.diff(joined.t_grid[joined.waypoint_index])[flags[1:-1].nonzero()[0] + 1]
    single_pass_time = np.diff(single.t_grid[single.waypoint_index])[
        flags[1:-1].nonzero()[0] + 1]
    # eq. 7: on the pass stages time is length over speed, in both
    np.testing.assert_allclose(pass_time * joined.speed_mps, single_pass_time
                               * single.speed_mps, rtol=1e-5)


def test_speed_limit_bounds_v_d_and_the_start_is_a_slowed_solution(robot, program, planned):
    joined, single, _, flags = planned
    limit = 0.8 * single.speed_mps
    slowed = plan_time_optimal(robot, program.q, intervals_per_stage=N_INTERVALS,
                               constant_speed_stages=flags, between_knots=False,
                               speed_limit_mps=limit, initial_trajectory=single)
    assert slowed.stats.success
    assert slowed.speed_mps == pytest.approx(limit, rel=1e-6)
    assert slowed.duration_s > single.duration_s
    # from the slowed solution IPOPT has little left to do
    assert slowed.stats.iterations < single.stats.iterations


def test_a_faster_piece_is_slowed_down_to_the_common_speed(robot, planned):
    """``_slowed``: the same path in time t / r (r = v_d / v_c), q̇ × r, q̈ × r², and the
    torque an independent Pinocchio RNEA of those, which is g(q) + r² (τ − g(q)): between the
    gravity torque and the planned one (so within the bound wherever both are)."""
    from planners.trajectory.dynamics import build_dynamics
    from planners.trajectory.pieces import _slowed

    _, single, _, _ = planned
    r = 0.8
    slowed = _slowed(build_dynamics(robot.model, robot.tcp_frame_id), single,
                     r * single.speed_mps)
    assert slowed.speed_mps == pytest.approx(r * single.speed_mps, rel=1e-15)
    assert slowed.duration_s == pytest.approx(single.duration_s / r, rel=1e-12)
    t = single.dense_times(7)
    np.testing.assert_allclose(slowed.sample(t / r).q, single.sample(t).q, atol=1e-12)
    np.testing.assert_allclose(slowed.sample(t / r).qd, r * single.sample(t).qd, atol=1e-12)
    data = robot.new_data()
    for q, qd, qdd, tau, tau0 in zip(slowed.q_grid, slowed.qd_grid, slowed.qdd_grid,
                                     slowed.tau_grid, single.tau_grid, strict=True):
        np.testing.assert_allclose(tau, pin.rnea(robot.model, data, q, qd, qdd), atol=1e-9)
        gravity = pin.computeGeneralizedGravity(robot.model, data, q)
        np.testing.assert_allclose(tau, gravity + r**2 * (tau0 - gravity), atol=1e-9)
    speed = np.array([np.linalg.norm(robot.tcp_jacobian_world(q, data)[:3] @ qd)
                      for q, qd in zip(slowed.q_grid, slowed.qd_grid, strict=True)])
    np.testing.assert_allclose(speed, slowed.tcp_speed_grid_mps, rtol=1e-9, atol=1e-12)


def test_a_slowed_piece_that_breaks_the_torque_bound_is_planned_again(robot, program,
                                                                      planned, monkeypatch):
    """Where the slowed piece would leave the torque bound (forced here), it is planned again
    with v_d bounded, from its solution: the plan is the same feasible point, one solve more."""
    import planners.trajectory.pieces as program_planning

    joined, _, pieces, flags = planned
    monkeypatch.setattr(program_planning, "_within_torque", lambda trajectory, tau_max: False)
    lines = []
    again = plan_program_in_pieces(robot, program.q, flags, pieces=pieces, workers=1,
                                   intervals_per_stage=N_INTERVALS, between_knots=False,
                                   progress=lines.append)
    assert again.stats.solves == joined.stats.solves + 1
    assert any("v_d <= " in line for line in lines)
    assert again.speed_mps == pytest.approx(joined.speed_mps, rel=_SPEED_RTOL)
    np.testing.assert_allclose(again.q_grid[again.waypoint_index], program.q, atol=1e-8)


def test_the_multipliers_carried_give_the_plan_of_the_trajectory_alone(robot, program,
                                                                         planned):
    """From ``initial_trajectory`` IPOPT starts from its multipliers too (its ``warm_start``):
    the same problem solved to the same plan (v_d, T_f, grid) as from the slowed trajectory
    alone, within the solver's tolerance (fewer iterations where the lazy rows and the
    binding set are many: ``benchmarks/bench_planner.py --programs``; on this small problem
    bounded at the knots only both take ~20). A warm solve that fails is solved again from the
    trajectory alone, with a warning."""
    from dataclasses import replace

    _, single, _, flags = planned
    assert single.warm_start is not None
    options = dict(intervals_per_stage=N_INTERVALS, constant_speed_stages=flags,
                   between_knots=False, speed_limit_mps=0.8 * single.speed_mps)
    warm = plan_time_optimal(robot, program.q, initial_trajectory=single, **options)
    alone = plan_time_optimal(robot, program.q,
                              initial_trajectory=replace(single, warm_start=None), **options)
    assert warm.stats.success and alone.stats.success
    assert warm.speed_mps == pytest.approx(alone.speed_mps, rel=1e-7)
    assert warm.duration_s == pytest.approx(alone.duration_s, rel=1e-6)
    np.testing.assert_allclose(warm.t_grid, alone.t_grid, atol=1e-5)

    with pytest.warns(RuntimeWarning, match="from initial_trajectory's multipliers ended"):
        failed = plan_time_optimal(robot, program.q, initial_trajectory=single,
                                   max_iterations=2, require_success=False, **options)
    assert failed.stats.solves == 2 and failed.stats.iterations == 4
    # a program's chained piece: the failed solve is the result, its piece planned again
    # another way
    alone_failed = plan_time_optimal(robot, program.q, initial_trajectory=single,
                                     max_iterations=2, require_success=False,
                                     retry_without_multipliers=False, **options)
    assert alone_failed.stats.solves == 1 and alone_failed.stats.iterations == 2
    assert not alone_failed.stats.success


def test_a_piece_that_fails_is_planned_again_bounded_by_the_others(robot, program, planned,
                                                                    monkeypatch):
    """A free solve of piece 0 that fails (as IPOPT's "Restoration_Failed" on the cylinder's
    first piece at a 60 mm margin) is planned again with v_d bounded by the slowest other
    piece; failing that too, the plan fails naming the piece."""
    import planners.trajectory.pieces as program_planning

    _, _, pieces, flags = planned
    real = program_planning._plan_piece
    calls = []

    def first_piece_fails_free(robot_, job, always=False):
        first = np.array_equal(job["waypoints_q"][0], program.q[0])
        calls.append((first, job.get("speed_limit_mps")))
        if first and (always or job.get("speed_limit_mps") is None):
            raise PlanningError("IPOPT failed with status Restoration_Failed: (test)")
        return real(robot_, job)

    monkeypatch.setattr(program_planning, "_plan_piece", first_piece_fails_free)
    lines = []
    again = plan_program_in_pieces(robot, program.q, flags, pieces=pieces, workers=1,
                                   intervals_per_stage=N_INTERVALS, between_knots=False,
                                   progress=lines.append)
    second_free = [limit for first, limit in calls if not first][0]
    assert second_free is None
    retry = [limit for first, limit in calls if first][1]
    piece_1_speed = plan_time_optimal(
        robot, program.q[pieces.bounds[1]:], intervals_per_stage=N_INTERVALS,
        between_knots=False, constant_speed_stages=flags[pieces.bounds[1]:],
        tool_curve=program_planning._curve_pieces(
            waypoint_curve(np.array([robot.tcp_pose(q).translation for q in program.q])),
            pieces.bounds[1], pieces.bounds[2])).speed_mps
    assert retry == pytest.approx(piece_1_speed, rel=1e-9)  # bounded by the other piece
    assert again.stats.success
    assert again.speed_mps <= piece_1_speed * (1.0 + _SPEED_RTOL)  # one v_d, the bound
    assert any("piece 0 of the program: IPOPT failed" in line for line in lines)

    monkeypatch.setattr(program_planning, "_plan_piece",
                        lambda r, job: first_piece_fails_free(r, job, always=True))
    with pytest.raises(PlanningError, match="piece 0 of the program: IPOPT failed"):
        plan_program_in_pieces(robot, program.q, flags, pieces=pieces, workers=1,
                               intervals_per_stage=N_INTERVALS, between_knots=False)


def _piece_of(job: dict, program, bounds: np.ndarray) -> int:
    """The piece of ``program`` (split at ``bounds``) whose waypoints ``job`` plans."""
    return next(i for i in range(bounds.size - 1) if np.array_equal(
        job["waypoints_q"], program.q[bounds[i]:bounds[i + 1] + 1]))


@pytest.fixture(scope="module")
def five_pieces(robot):
    """Five passes of 12 stages, turns of 4: pieces 1, 2, 3 have the same stages."""
    pattern = RasterPattern(step_over_m=0.006, margin_m=0.105, waypoint_spacing_m=0.05,
                            direction_rad=0.5 * np.pi, turn_waypoints=3)
    program = raster_waypoints(robot, default_workpiece("ur10", "blade"), pattern)
    flags = program.raster.stage_on_pass()
    pieces = split_at_turns(flags, min_stages=4)
    assert pieces.n_pieces == 5
    return program, flags, pieces


def test_pieces_start_from_the_pass_before_in_the_same_direction(robot, five_pieces,
                                                                  monkeypatch):
    """Piece 3 starts from piece 1's solution moved onto its waypoints (the same stages two
    apart), piece 4 from piece 2's (the last piece ends on its pass: piece 2's turn after it
    dropped), piece 0 from piece 2's (the first starts on its pass: the turn before it
    dropped); pieces 1 and 2 from the guess. The slowest piece is planned again from the starts
    it has not had; the plan is a feasible point of the single problem at the slowest piece's
    speed."""
    import planners.trajectory.pieces as program_planning

    program, flags, pieces = five_pieces
    real = program_planning._plan_piece
    calls = []

    def recorded(robot_, job):
        result = real(robot_, job)
        calls.append((job, result))
        return result

    monkeypatch.setattr(program_planning, "_plan_piece", recorded)
    joined = plan_program_in_pieces(robot, program.q, flags, pieces=pieces, workers=1,
                                    intervals_per_stage=N_INTERVALS, between_knots=False)
    b = pieces.bounds

    def piece_of(job) -> int:
        return _piece_of(job, program, b)

    first = {piece_of(job): (job, result) for job, result in calls[:5]}
    assert sorted(first) == [0, 1, 2, 3, 4]  # one solve per piece
    # a start waits for its source's solution: 1 and 2 first, in this process in order
    assert [piece_of(job) for job, _ in calls[:2]] == [1, 2]
    started = sorted(i for i, (job, _) in first.items() if "initial_trajectory" in job)
    assert started == [0, 3, 4]
    for target, source in ((3, 1), (4, 2), (0, 2)):
        job = first[target][0]
        start = job["initial_trajectory"]
        np.testing.assert_allclose(start.q_grid[start.waypoint_index],
                                   program.q[b[target]:b[target + 1] + 1], atol=1e-12)
        assert job["max_iterations"] == program_planning._WARM_MAX_ITERATIONS
        # each stage's Δt_p from the source piece's stage it was mapped from
        stages = program_planning._stages_between(
            [{"constant_speed_stages": flags[b[i]:b[i + 1]]} for i in range(5)], source, target)
        np.testing.assert_array_equal(start.stage_dt_s, first[source][1].stage_dt_s[stages])
    # planned again: only the slowest piece of the first round, and from other starts
    slowest = min(first, key=lambda i: first[i][1].speed_mps)
    for job, _ in calls[5:]:
        assert piece_of(job) == slowest
    # v_d: the slowest piece's fastest solution, or the next slowest piece
    best = [max(r.speed_mps for job, r in calls if piece_of(job) == i) for i in range(5)]
    assert joined.speed_mps == pytest.approx(min(best), rel=_SPEED_RTOL)
    _assert_feasible_point(robot, program, joined, pieces, flags)


def test_a_piece_whose_start_fails_is_planned_again_bounded(robot, five_pieces, monkeypatch):
    """Piece 3's solve from piece 1's solution fails (forced): the first round goes on without
    planning it again (a chain does not wait for it), and it is planned from the spline guess
    with v_d bounded by the slowest other piece (as a piece whose solve from the guess
    fails)."""
    import planners.trajectory.pieces as program_planning

    program, flags, pieces = five_pieces
    real = program_planning._plan_piece
    calls = []
    b = pieces.bounds

    results = []

    def warm_fails(robot_, job):
        calls.append(job)
        if np.array_equal(job["waypoints_q"], program.q[b[3]:b[4] + 1]) \
                and "initial_trajectory" in job:
            raise PlanningError("IPOPT failed with status Maximum_Iterations_Exceeded (test)")
        results.append((job, result := real(robot_, job)))
        return result

    monkeypatch.setattr(program_planning, "_plan_piece", warm_fails)
    lines = []
    joined = plan_program_in_pieces(robot, program.q, flags, pieces=pieces, workers=1,
                                    intervals_per_stage=N_INTERVALS, between_knots=False,
                                    progress=lines.append)
    def piece_of(job) -> int:
        return _piece_of(job, program, b)

    tries = [k for k, job in enumerate(calls) if piece_of(job) == 3]
    assert len(tries) == 2
    assert "initial_trajectory" in calls[tries[0]]
    again = calls[tries[1]]
    assert "initial_trajectory" not in again
    # after every other piece's first solve (the chain went on), bounded by the slowest of
    # their fastest solutions
    assert sorted({piece_of(job) for job in calls[:tries[1]]} - {3}) == [0, 1, 2, 4]
    fastest = {i: max(t.speed_mps for job, t in results if piece_of(job) == i)
               for i in (0, 1, 2, 4)}
    assert again["speed_limit_mps"] == pytest.approx(min(fastest.values()), rel=1e-12)
    assert any("piece 3 of the program: IPOPT failed" in line for line in lines)
    _assert_feasible_point(robot, program, joined, pieces, flags)


def test_bad_program_input_is_named(robot, program):
    flags = program.raster.stage_on_pass()
    with pytest.raises(PlanningError, match="sets speed_limit_mps per piece"):
        plan_program_in_pieces(robot, program.q, flags, speed_limit_mps=0.1)
    with pytest.raises(PlanningError, match="no turn to split"):
        plan_program_in_pieces(robot, program.q, np.ones(len(flags), dtype=bool))
    with pytest.raises(PlanningError, match="must be 24 bools"):
        plan_program_in_pieces(robot, program.q, flags[:-1])
    with pytest.raises(PlanningError, match="bounds must rise"):
        plan_program_in_pieces(robot, program.q, flags, pieces=ProgramPieces(np.array([0, 30])))
    with pytest.raises(PlanningError, match="workers"):
        plan_program_in_pieces(robot, program.q, flags, workers=0)
    with pytest.raises(PlanningError, match="tool_curve misses"):
        curve = waypoint_curve(np.array([robot.tcp_pose(q).translation for q in program.q])
                               + 0.01)
        plan_time_optimal(robot, program.q, tool_curve=curve)
    with pytest.raises(PlanningError, match="initial_trajectory must be"):
        plan_time_optimal(robot, program.q, initial_trajectory="not a trajectory")


@pytest.mark.slow
def test_worker_processes_give_the_same_plan(robot, program, planned):
    """The pieces planned in two spawned processes: the same IPOPT runs, the same plan."""
    joined, _, pieces, flags = planned
    lines = []
    parallel = plan_program_in_pieces(robot, program.q, flags, pieces=pieces, workers=2,
                                      intervals_per_stage=N_INTERVALS, between_knots=False,
                                      progress=lines.append)
    assert parallel.speed_mps == pytest.approx(joined.speed_mps, rel=1e-12)
    np.testing.assert_allclose(parallel.q_grid, joined.q_grid, atol=1e-12)
    assert parallel.stats.iterations == joined.stats.iterations
    # a progress line per planned piece: every piece once, the faster ones again
    assert pieces.n_pieces <= len(lines) < 2 * pieces.n_pieces
    assert all(line.startswith("piece ") and "iterations" in line for line in lines)


@pytest.mark.slow
def test_ray_tasks_give_the_same_plan(robot, program, planned):
    """The pieces as Ray tasks on a local Ray (the executor ``finish --address`` builds): the
    same IPOPT runs as in this process, so the same plan."""
    pytest.importorskip("ray")
    from baselines.ray_cluster import RayTaskExecutor

    joined, _, pieces, flags = planned
    executor = RayTaskExecutor("local", num_cpus_per_task=1.0)
    try:
        on_ray = plan_program_in_pieces(robot, program.q, flags, pieces=pieces,
                                        executor=executor, intervals_per_stage=N_INTERVALS,
                                        between_knots=False)
    finally:
        executor.shutdown()
    assert on_ray.speed_mps == pytest.approx(joined.speed_mps, rel=1e-12)
    np.testing.assert_allclose(on_ray.q_grid, joined.q_grid, atol=1e-12)
    assert on_ray.stats.iterations == joined.stats.iterations
