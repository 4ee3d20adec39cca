"""A solution moved onto another piece's waypoints (``planners.trajectory.moved_start``).

Properties: the waypoints exactly at their grid nodes (eq. 8) and rest at both ends (eq. 4);
the collocation defects (eq. 3 and the Hermite midpoint) of the source kept on every interval
that is a whole copy of a source interval, because the waypoint correction Δ(t) is a cubic
spline in time, for which Simpson's rule and Hermite interpolation are exact; every variable's
and constraint item's multipliers those of its source. Tolerances: rounding (1e-9 on defects
of size h · q̇ ~ 1e-2) and IPOPT's 1e-8.
"""

from __future__ import annotations

import numpy as np
import pytest

from planners.errors import PlanningError
from planners.parts import default_workpiece
from planners.programs import RasterPattern, raster_waypoints
from planners.robot import load_robot
from planners.trajectory.collocation import plan_time_optimal, variable_indices
from planners.trajectory.moved_start import moved_onto, stage_map
from planners.trajectory.pieces import split_at_turns

N_INTERVALS = 4


def _flags(text: str) -> np.ndarray:
    return np.array([c == "c" for c in text])


@pytest.mark.parametrize(("source", "target", "expected"), [
    ("..cccc..", "..cccc..", [0, 1, 2, 3, 4, 5, 6, 7]),  # the same stages
    ("..ccc..", "..ccccc..", [0, 1, 2, 3, 3, 3, 4, 5, 6]),  # the run's middle repeated
    ("..ccccc..", "..ccc..", [0, 1, 2, 5, 6, 7, 8]),  # and dropped
    ("..cccc..", "cccc..", [2, 3, 4, 5, 6, 7]),  # a first piece: no turn before its pass
    ("..cccc..", "..ccccc", [0, 1, 2, 3, 4, 4, 5]),  # a last piece: none after it
    ("..cccc..", "...cccc..", None),  # another turn
    ("cccc..", "..cccc..", None),  # a turn the source does not have
    ("..cc.cc..", "..cc.ccc..", None),  # two runs
])
def test_stage_map(source, target, expected):
    mapped = stage_map(_flags(source), _flags(target))
    if expected is None:
        assert mapped is None
    else:
        np.testing.assert_array_equal(mapped, expected)
        # a constant-speed stage from a constant-speed stage, a free one from a free one
        np.testing.assert_array_equal(_flags(source)[mapped], _flags(target))


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur10")


@pytest.fixture(scope="module")
def dome_pieces(robot):
    """Pieces 1 and 3 of a coarse dome raster: the same turns, 5 and 6 pass stages."""
    pattern = RasterPattern(margin_m=0.06, waypoint_spacing_m=0.05, step_over_m=0.01,
                            turn_waypoints=3)
    program = raster_waypoints(robot, default_workpiece("ur10", "dome"), pattern)
    flags = program.raster.stage_on_pass()
    b = split_at_turns(flags, min_stages=4).bounds
    pieces = [(program.q[b[i]:b[i + 1] + 1], flags[b[i]:b[i + 1]]) for i in (1, 3)]
    assert [int(f.sum()) for _, f in pieces] == [5, 6]
    return pieces


@pytest.fixture(scope="module")
def source(robot, dome_pieces):
    q, flags = dome_pieces[0]
    return plan_time_optimal(robot, q, constant_speed_stages=flags,
                             intervals_per_stage=N_INTERVALS)


def _defects(t):
    """Simpson (eq. 3) and Hermite midpoint defects of x = [q; q̇], f = [q̇; q̈], per interval."""
    h = np.diff(t.t_grid)[:, None]
    x = np.hstack([t.q_grid, t.qd_grid])
    f = np.hstack([t.qd_grid, t.qdd_grid])
    x_mid, f_mid = np.hstack([t.q_mid, t.qd_mid]), np.hstack([t.qd_mid, t.qdd_mid])
    simpson = x[1:] - x[:-1] - h / 6.0 * (f[:-1] + 4.0 * f_mid + f[1:])
    hermite = x_mid - 0.5 * (x[:-1] + x[1:]) - h / 8.0 * (f[:-1] - f[1:])
    return np.hstack([simpson, hermite])


def test_moved_onto_its_own_waypoints_is_the_source(source):
    same = moved_onto(source, np.arange(source.n_stages), source.q_grid[source.waypoint_index])
    for name in ("t_grid", "q_grid", "qd_grid", "qdd_grid", "q_mid", "qd_mid", "qdd_mid",
                 "stage_dt_s"):
        np.testing.assert_allclose(getattr(same, name), getattr(source, name), atol=1e-12,
                                   err_msg=name)
    np.testing.assert_array_equal(same.warm_start.bound_multipliers,
                                  source.warm_start.bound_multipliers)
    for name, values in source.warm_start.constraint_multipliers.items():
        np.testing.assert_array_equal(same.warm_start.constraint_multipliers[name], values)
        np.testing.assert_array_equal(same.warm_start.constraint_anchors[name],
                                      source.warm_start.constraint_anchors[name])


def test_a_solution_moved_onto_a_longer_pass(robot, source, dome_pieces):
    """Piece 1's solution onto piece 3 (one pass stage more): waypoints and rest exact, the
    source's defects on every interval copied whole, the multipliers of the source items."""
    q_target, flags_target = dome_pieces[1]
    stages = stage_map(dome_pieces[0][1], flags_target)
    moved = moved_onto(source, stages, q_target)
    np.testing.assert_array_equal(moved.q_grid[moved.waypoint_index], q_target)
    for name in ("qd_grid", "qdd_grid"):
        assert not np.any(getattr(moved, name)[[0, -1]])
    np.testing.assert_allclose(moved.stage_dt_s, source.stage_dt_s[stages], rtol=0, atol=0)
    # target interval j is a copy of source interval interval[j]; whole where both its nodes
    # come from one source stage and it is neither end interval (q̇, q̈ set to rest there)
    first = source.waypoint_index[stages]
    interval = np.concatenate([a + np.arange(N_INTERVALS) for a in first])
    seam = np.zeros(interval.size, dtype=bool)
    for p in range(stages.size - 1):
        if stages[p + 1] != stages[p] + 1:
            seam[(p + 1) * N_INTERVALS - 1] = True
    whole = ~seam
    whole[[0, -1]] = False
    assert seam.sum() == 1  # one stage repeated
    np.testing.assert_allclose(_defects(moved)[whole], _defects(source)[interval[whole]],
                               atol=1e-9)
    # not a trivial move: the waypoints differ from the source's by far more than that
    assert np.abs(q_target[:-1] - source.q_grid[source.waypoint_index[stages]]).max() > 1e-2
    # multipliers: every variable's (λ_x) and every constraint item's from its source
    n = robot.nq
    grid_s, mid_s, dt_s, _ = variable_indices(n, source.intervals_per_stage)
    grid_t, mid_t, dt_t, _ = variable_indices(n, moved.intervals_per_stage)
    node = np.concatenate([interval, [source.t_grid.size - 1]])
    lam_s, lam_t = source.warm_start.bound_multipliers, moved.warm_start.bound_multipliers
    np.testing.assert_array_equal(lam_t[grid_t], lam_s[grid_s[:, node]])
    np.testing.assert_array_equal(lam_t[mid_t], lam_s[mid_s[:, interval]])
    np.testing.assert_array_equal(lam_t[dt_t], lam_s[dt_s[stages]])
    name = next(k for k in source.warm_start.constraint_multipliers if k.startswith("collocation"))
    rows_s = source.warm_start.constraint_multipliers[name].reshape(source.t_grid.size - 1, -1)
    np.testing.assert_array_equal(moved.warm_start.constraint_anchors[name], grid_t[0, :-1])
    np.testing.assert_array_equal(
        moved.warm_start.constraint_multipliers[name].reshape(interval.size, -1),
        rows_s[interval])
    # and IPOPT solves piece 3 from it
    planned = plan_time_optimal(robot, q_target, constant_speed_stages=flags_target,
                                intervals_per_stage=N_INTERVALS, initial_trajectory=moved)
    assert planned.stats.success


def test_moved_onto_names_a_bad_stage_map(source):
    with pytest.raises(PlanningError, match="one of the .* source stages"):
        moved_onto(source, np.arange(source.n_stages - 1),
                   source.q_grid[source.waypoint_index])
    with pytest.raises(PlanningError, match="one of the .* source stages"):
        moved_onto(source, np.full(source.n_stages, source.n_stages),
                   source.q_grid[source.waypoint_index])
