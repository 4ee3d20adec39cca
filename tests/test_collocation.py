"""The multi-stage time-optimal NLP (docs/paper.md §2) on small UR5 cases.

Tolerances: IPOPT runs with tol = constr_viol_tol = 1e-8 on scaled constraints, so constraint
residuals are ~1e-8 of their scale; fixed variables (waypoints, rest) are exact.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from planner_cases import ik_waypoints

from planners.errors import PlanningError
from planners.robot import load_robot
from planners.trajectory import distance_to_curve, waypoint_curve
from planners.trajectory.collocation import CurvatureBound, plan_time_optimal
from planners.trajectory.nlp_blocks import compiler_available

N_INTERVALS = 4
BETWEEN_KNOTS = 1.15  # curvature over its bound between the knots (see the curvature test)


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur5")


@pytest.fixture(scope="module")
def waypoints(robot):
    return ik_waypoints(robot, 4, scale=0.3)


@pytest.fixture(scope="module")
def solved(robot, waypoints):
    return plan_time_optimal(robot, waypoints, intervals_per_stage=N_INTERVALS, jit=False)


def test_solver_statistics(solved):
    stats = solved.stats
    assert stats.success and stats.status == "Solve_Succeeded"
    assert stats.iterations > 0 and stats.n_variables > 0 and stats.n_constraints > 0
    assert stats.build_time_s > 0 and stats.solve_time_s > 0
    assert solved.duration_s == pytest.approx(np.sum(solved.stage_dt_s * N_INTERVALS), rel=1e-12)


def test_every_waypoint_passed_exactly_at_rest_ends(solved, waypoints):
    np.testing.assert_allclose(solved.q_grid[solved.waypoint_index], waypoints, atol=1e-8)
    np.testing.assert_array_equal(solved.waypoint_index, np.arange(4) * N_INTERVALS)
    for k in (0, -1):
        np.testing.assert_allclose(solved.qd_grid[k], 0.0, atol=1e-12)
        np.testing.assert_allclose(solved.qdd_grid[k], 0.0, atol=1e-12)


def test_bounds_respected_at_grid_points_and_midpoints(solved, robot):
    tau_max = 0.7 * robot.effort_limits
    for q, qd, qdd, tau in ((solved.q_grid, solved.qd_grid, solved.qdd_grid, solved.tau_grid),
                            (solved.q_mid, solved.qd_mid, solved.qdd_mid, solved.tau_mid)):
        assert np.all(q >= robot.position_lower - 1e-8) and np.all(q <= robot.position_upper + 1e-8)
        assert np.all(np.abs(qd) <= robot.velocity_limits + 1e-8)
        assert np.all(np.abs(qdd) <= robot.acceleration_limits + 1e-8)
        assert np.all(np.abs(tau) <= tau_max * (1 + 1e-7))
    assert np.all(solved.stage_dt_s >= 1e-4 - 1e-12) and np.all(solved.stage_dt_s <= 0.2 + 1e-12)


def _dense_excess(traj, robot) -> tuple[float, float]:
    """Independent check on 40 samples per interval of eq. 12: max |q̈| / q̈_max − 1, and the
    spread (max − min) / v_d of the tool speed (Pinocchio) on the constant-speed intervals."""
    t = traj.dense_times(40)
    s = traj.sample(t)
    data = robot.new_data()
    speed = np.array([np.linalg.norm(robot.tcp_jacobian_world(q, data)[:3] @ qd)
                      for q, qd in zip(s.q, s.qd, strict=True)])
    k = np.clip(np.searchsorted(traj.t_grid, t, side="right") - 1, 0, traj.t_grid.size - 2)
    steady = (traj.speed_constrained[:-1] & traj.speed_constrained[1:])[k]
    return (float(np.max(np.abs(s.qdd) / robot.acceleration_limits)) - 1.0,
            float(np.ptp(speed[steady]) / traj.speed_mps))


def test_acceleration_and_speed_hold_between_the_knots(solved, robot, waypoints):
    """Default (``between_knots``): |q̈| ≤ (1 + 1/24) q̈_max on dense samples (the q̈ rows h/6
    apart, see the bang-bang test) and the tool speed within a 2 % spread where it is imposed
    (band rows ±0.5 %; an interval without rows straying over 1 % gets them). Bounded at
    the knots only, this case's q̈ bulges past both."""
    acceleration_excess, speed_spread = _dense_excess(solved, robot)
    assert acceleration_excess <= 1 / 24 + 1e-6
    assert speed_spread <= 0.02
    knots_only = plan_time_optimal(robot, waypoints, intervals_per_stage=N_INTERVALS, jit=False,
                                   between_knots=False)
    acceleration_excess, speed_spread = _dense_excess(knots_only, robot)
    assert acceleration_excess > 0.1 and speed_spread > 0.02
    assert knots_only.stats.success


def test_speed_band_from_no_edges_holds_the_same_bounds(solved, robot, waypoints):
    """``speed_band_edges=False`` (the program planner's pieces): the first solve has no band
    rows; the dense check adds them where the speed strays over 1 %, so the q̈ bound and the
    2 % spread hold as with the edges, and the same problem is solved (v_d within 0.1 %)."""
    plan = plan_time_optimal(robot, waypoints, intervals_per_stage=N_INTERVALS, jit=False,
                             speed_band_edges=False)
    acceleration_excess, speed_spread = _dense_excess(plan, robot)
    assert plan.stats.success
    assert acceleration_excess <= 1 / 24 + 1e-6
    assert speed_spread <= 0.02
    if plan.warm_start.speed_band_intervals.any():  # added by the check: a second solve
        assert plan.stats.solves > 1
    assert plan.speed_mps == pytest.approx(solved.speed_mps, rel=1e-3)


def test_torques_are_inverse_dynamics(solved, robot):
    data = robot.new_data()
    for q, qd, qdd, tau in ((solved.q_grid, solved.qd_grid, solved.qdd_grid, solved.tau_grid),
                            (solved.q_mid, solved.qd_mid, solved.qdd_mid, solved.tau_mid)):
        expected = np.array([pin.rnea(robot.model, data, *x) for x in zip(q, qd, qdd,
                                                                          strict=True)])
        np.testing.assert_allclose(tau, expected, atol=1e-9)


def test_constant_speed_where_imposed_and_below_on_end_stages(solved, robot):
    mask = solved.speed_constrained
    # Interior stage (stage 1 of 3) with its boundary nodes; the end stages ramp.
    np.testing.assert_array_equal(np.flatnonzero(mask), np.arange(N_INTERVALS, 2 * N_INTERVALS + 1))
    data = robot.new_data()
    speed = np.array([np.linalg.norm(robot.tcp_jacobian_world(q, data)[:3] @ qd)
                      for q, qd in zip(solved.q_grid, solved.qd_grid, strict=True)])
    np.testing.assert_allclose(speed, solved.tcp_speed_grid_mps, atol=1e-12)
    np.testing.assert_allclose(speed[mask], solved.speed_mps, atol=1e-7)
    assert np.all(speed[~mask] <= solved.speed_mps + 1e-7)


def test_collocation_defects_vanish(solved):
    """The eq. 12 interpolant built from F alone reproduces the next node (Simpson, eq. 3) and
    the midpoint states (Hermite condition) to solver tolerance."""
    s = solved.sample(solved.t_grid)
    np.testing.assert_allclose(s.q, solved.q_grid, atol=1e-8)
    np.testing.assert_allclose(s.qd, solved.qd_grid, atol=1e-7)
    mid = solved.sample(0.5 * (solved.t_grid[1:] + solved.t_grid[:-1]))
    np.testing.assert_allclose(mid.q, solved.q_mid, atol=1e-8)
    np.testing.assert_allclose(mid.qd, solved.qd_mid, atol=1e-7)
    np.testing.assert_allclose(mid.qdd, solved.qdd_mid, atol=1e-12)


def test_independent_integration_of_velocity(solved):
    """Integrating the interpolated q̇ (the cubic built from q̈, eq. 12) by dense trapezoids
    reaches the grid positions: the Simpson defect (eq. 3) makes the integral of that cubic
    over each interval equal q_{k+1} − q_k. Trapezoid error ≤ T dt² max|q⃛| / 12 ≈ 1e-8 rad."""
    t = solved.dense_times(400)
    s = solved.sample(t)
    q_int = s.q[0] + np.concatenate([np.zeros((1, 6)), np.cumsum(
        0.5 * (s.qd[1:] + s.qd[:-1]) * np.diff(t)[:, None], axis=0)])
    np.testing.assert_allclose(q_int[::400], solved.q_grid, atol=1e-7)


def test_path_tolerance_holds_at_grid_points_and_midpoints(solved, robot, waypoints):
    curve = waypoint_curve(np.array([robot.tcp_pose(q).translation for q in waypoints]))
    points = np.array([robot.tcp_pose(q).translation
                       for q in np.vstack([solved.q_grid, solved.q_mid])])
    assert np.max(distance_to_curve(curve, points)) <= 1e-3 + 1e-8
    assert solved.max_path_deviation_m >= np.max(distance_to_curve(curve, points)) - 1e-9


def test_strict_speed_variant_is_slower_or_equal(solved, robot, waypoints):
    strict = plan_time_optimal(robot, waypoints, intervals_per_stage=N_INTERVALS,
                               ramp_end_stages=False, jit=False)
    assert strict.speed_constrained[1:-1].all() and not strict.speed_constrained[[0, -1]].any()
    assert strict.duration_s >= solved.duration_s - 1e-6


def test_intervals_per_stage_sequence(robot, waypoints):
    traj = plan_time_optimal(robot, waypoints, intervals_per_stage=[3, 4, 3],
                             path_tolerance_m=None, jit=False)
    np.testing.assert_array_equal(traj.waypoint_index, [0, 3, 7, 10])
    np.testing.assert_allclose(traj.q_grid[traj.waypoint_index], waypoints, atol=1e-8)


@pytest.mark.parametrize("between_knots", [False, True])
def test_single_joint_rest_to_rest_is_bang_bang(robot, between_knots):
    """One joint moving d = 0.4 rad with the acceleration bound active: T* = 2 sqrt(d / a).
    The collocated q̈ is continuous and zero at the rest ends, so T_n exceeds T* by a
    first-order error, halving with n: measured 3.5 % at n = 10 bounded at the knots only,
    6.0 % bounded between them too (q̈ can no longer bulge past the bound). At the knots only,
    the bound is active at a knot; bounded between them too, the dense maximum of the
    quadratic q̈ (eq. 12) reaches the bound and exceeds it by at most 1/24 (the samples h/6
    apart)."""
    q0 = np.array([0.0, -1.5, 1.5, -1.5, -1.57, 0.0])
    q1 = q0 + np.array([0.4, 0, 0, 0, 0, 0])
    limit = robot.acceleration_limits[0]
    t_star = 2.0 * np.sqrt(0.4 / limit)
    err = []
    for n in (10, 20):
        traj = plan_time_optimal(robot, np.array([q0, q1]), intervals_per_stage=n,
                                 path_tolerance_m=None, jit=False, between_knots=between_knots)
        err.append(traj.duration_s / t_star - 1.0)
        dense = np.max(np.abs(traj.sample(traj.dense_times(60)).qdd[:, 0]))
        if between_knots:
            assert limit * (1 - 1e-6) <= dense <= limit * (1 + 1 / 24 + 1e-6)
        else:
            assert np.max(np.abs(traj.qdd_grid[:, 0])) == pytest.approx(limit, rel=1e-6)
    assert 0.0 < err[0] < (0.07 if between_knots else 0.05)
    assert 0.4 < err[1] / err[0] < 0.6


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda w: w[:, :5], r"shape"),
        (lambda w: w[:1], r"shape"),
        (lambda w: np.where(np.arange(w.size).reshape(w.shape) == 7, np.nan, w),
         r"waypoint 1 joint shoulder_lift_joint is not finite"),
        (lambda w: np.where(np.arange(w.size).reshape(w.shape) == 14, 3.5, w),
         r"waypoint 2 joint elbow_joint = 3.5000 rad is above"),
        (lambda w: np.vstack([w[:2], w[1:]]), r"waypoints 1 and 2 are repeated"),
    ],
)
def test_bad_waypoints_raise(robot, waypoints, mutate, match):
    with pytest.raises(PlanningError, match=match):
        plan_time_optimal(robot, mutate(waypoints.copy()), intervals_per_stage=2, jit=False)


def test_bad_options_raise(robot, waypoints):
    with pytest.raises(PlanningError, match="intervals_per_stage"):
        plan_time_optimal(robot, waypoints, intervals_per_stage=[3, 3], jit=False)
    with pytest.raises(PlanningError, match="torque_fraction"):
        plan_time_optimal(robot, waypoints, torque_fraction=1.5, jit=False)
    # IPOPT's own refusals (unknown name, invalid value, a linear solver that does not load,
    # which IPOPT finds only when it solves) come before the build
    for options, match in (({"no_such_option": 1}, "No such IPOPT option: no_such_option"),
                           ({"linear_solver": "pardisomkl"}, "Invalid options"),
                           ({"linear_solver": "pardiso"}, "Invalid_Option")):
        with pytest.raises(PlanningError, match=match):
            plan_time_optimal(robot, waypoints, jit=False, ipopt_options=options)


def test_midpoint_torque_bound_is_added_when_violated(robot, waypoints, solved):
    """At 20 % of the effort the grid-only solve leaves a midpoint torque above its bound; the
    planner solves again with midpoints bounded and ends inside, at the optimum of the problem
    bounded everywhere from the start (T_f to the solver tolerance; v_d is not unique here:
    with ramp end stages several speeds give the same T_f). With the default 70 % one solve
    suffices and the midpoint torques are inside anyway (test above)."""
    assert solved.stats.solves == 1
    tau_max = 0.2 * robot.effort_limits
    lazy = plan_time_optimal(robot, waypoints, intervals_per_stage=N_INTERVALS,
                             torque_fraction=0.2, jit=False)
    eager = plan_time_optimal(robot, waypoints, intervals_per_stage=N_INTERVALS,
                              torque_fraction=0.2, jit=False, midpoint_torque="always")
    assert lazy.stats.solves == 2 and eager.stats.solves == 1
    for traj in (lazy, eager):
        assert np.all(np.abs(traj.tau_mid) <= tau_max * (1 + 1e-6))
        assert np.all(np.abs(traj.tau_grid) <= tau_max * (1 + 1e-6))
    assert lazy.duration_s == pytest.approx(eager.duration_s, rel=1e-7)
    with pytest.raises(PlanningError, match="midpoint_torque must be one of"):
        plan_time_optimal(robot, waypoints, midpoint_torque="never", jit=False)


def test_infeasible_problem_names_status_and_constraint(robot, waypoints):
    """Δt_p ≤ 10 ms leaves 0.12 s for the whole path: beyond the acceleration limits."""
    with pytest.raises(PlanningError, match=r"IPOPT failed with status [A-Z][A-Za-z_]+: most "
                                            r"violated constraint group: [a-z]"):
        plan_time_optimal(robot, waypoints, intervals_per_stage=N_INTERVALS,
                          dt_bounds_s=(1e-4, 1e-2), jit=False)


def test_gravity_at_a_rest_end_over_the_bound_is_named_before_solving(robot, waypoints):
    with pytest.raises(PlanningError, match=r"at rest at waypoint 0 joint shoulder_lift_joint "
                                            r"holds [0-9.]+ N m of gravity torque"):
        plan_time_optimal(robot, waypoints, torque_fraction=0.01, jit=False)


@pytest.mark.skipif(not compiler_available(), reason="no C compiler")
def test_compiled_cached_derivatives_give_the_same_plan(robot, waypoints, solved, tmp_path,
                                                       monkeypatch):
    """The jit path (compiled derivative blocks, cached by a hash of their source, each block
    recorded by a hash of its constraint function) solves the same NLP: the same iterates up
    to round-off, so the same optimum to the solver tolerance; a second plan with other
    waypoints of the same robot and grid loads every block from its record (no symbolic
    derivatives built, nothing compiled or written); with the libraries gone, the records
    are not trusted and the plan is compiled again, with the same result."""
    import planners.trajectory.nlp_blocks as nlp_blocks

    first = plan_time_optimal(robot, waypoints, intervals_per_stage=N_INTERVALS, jit=True,
                              jit_cache=tmp_path)
    files = sorted(tmp_path.iterdir())
    assert files and {p.suffix for p in files} == {".so", ".sha256", ".npz"}
    assert first.speed_mps == pytest.approx(solved.speed_mps, rel=1e-6)
    np.testing.assert_allclose(first.q_grid, solved.q_grid, atol=1e-6)
    stamps = [p.stat().st_mtime_ns for p in files]
    built = []
    real = nlp_blocks._derivative_functions
    monkeypatch.setattr(nlp_blocks, "_derivative_functions",
                        lambda block: built.append(block.name) or real(block))
    other = waypoints.copy()
    other[1:-1] += 0.01  # other waypoints, same robot and grid: same compiled code
    plan_time_optimal(robot, other, intervals_per_stage=N_INTERVALS, jit=True, jit_cache=tmp_path)
    assert built == []
    assert sorted(tmp_path.iterdir()) == files
    assert [p.stat().st_mtime_ns for p in files] == stamps
    for library in tmp_path.glob("*.so"):
        library.unlink()
    again = plan_time_optimal(robot, waypoints, intervals_per_stage=N_INTERVALS, jit=True,
                              jit_cache=tmp_path)
    assert built and again.speed_mps == pytest.approx(first.speed_mps, rel=1e-9)


@pytest.mark.skipif(not compiler_available(), reason="no C compiler")
def test_automatic_jit_compiles_small_grids_only_with_the_cache(robot, waypoints, tmp_path,
                                                                monkeypatch):
    """``jit=None`` compiles the derivative code of a small grid (13 points, far below the
    200 that repay a compile without the cache) when the cache is on: the compile is paid
    once per robot and block structure. Without the cache the small grid is not compiled."""
    import planners.trajectory.nlp_blocks as nlp_blocks

    compiled = []
    real = nlp_blocks._compile_libraries
    monkeypatch.setattr(nlp_blocks, "_compile_libraries",
                        lambda functions, cache_dir=None: compiled.append(cache_dir)
                        or real(functions, cache_dir))
    options = dict(intervals_per_stage=N_INTERVALS, max_iterations=1, require_success=False)
    plan_time_optimal(robot, waypoints, jit_cache=False, **options)
    assert compiled == []
    plan_time_optimal(robot, waypoints, jit_cache=tmp_path, **options)
    assert compiled == [tmp_path] and any(tmp_path.glob("*.so"))


@pytest.mark.skipif(not compiler_available(), reason="no C compiler")
@pytest.mark.parametrize("damage", ["truncate", "overwrite", "no checksum"])
def test_a_damaged_cached_library_is_compiled_again(tmp_path, damage):
    """A cached derivative library that is not the one stored (cut short, overwritten, or
    without its checksum) is never loaded (loading a truncated .so kills the process): it is
    compiled again, gives the right values, and the cache holds an intact copy afterwards."""
    import casadi as ca

    from planners.trajectory.nlp_blocks import _compile

    x = ca.SX.sym("x", 2)
    function = ca.Function("cache_probe", [x], [ca.sin(x[0]) * x[1] ** 2])
    _compile([function], tmp_path)
    (library,) = tmp_path.glob("*.so")
    intact = library.read_bytes()
    if damage == "truncate":
        library.write_bytes(intact[: len(intact) // 3])
    elif damage == "overwrite":
        library.write_bytes(intact[::-1])
    else:
        library.with_suffix(".sha256").unlink()
    (compiled,) = _compile([function], tmp_path)
    assert float(compiled([0.3, 2.0])) == pytest.approx(np.sin(0.3) * 4.0, rel=1e-12)
    assert library.read_bytes() == intact


def test_amf_ordering_gives_the_plan_of_mumps_automatic_choice(robot, waypoints, solved):
    """The default fill-reducing ordering of the KKT factorization is MUMPS's AMF (faster on
    large programs, see ``_ipopt_options``); MUMPS's automatic choice, still selectable, solves
    the same problem to the same plan (v_d, T_f, trajectory) within the solver tolerance."""
    from planners.trajectory.collocation import _ipopt_options

    assert _ipopt_options(True, 1e-8, 10, False)["ipopt.mumps_pivot_order"] == 2
    auto = plan_time_optimal(robot, waypoints, intervals_per_stage=N_INTERVALS, jit=False,
                             ipopt_options={"mumps_pivot_order": 7})
    assert auto.stats.success and solved.stats.success
    assert auto.speed_mps == pytest.approx(solved.speed_mps, rel=1e-6)
    assert auto.duration_s == pytest.approx(solved.duration_s, rel=1e-8)
    for name in ("q_grid", "qd_grid", "qdd_grid", "q_mid", "qd_mid", "qdd_mid"):
        np.testing.assert_allclose(getattr(auto, name), getattr(solved, name), atol=1e-6)
    np.testing.assert_allclose(auto.t_grid, solved.t_grid, atol=1e-8)


def test_stage_length_is_the_waypoint_curve_arc_length(solved, robot, waypoints):
    """Eq. 7 on the constant-speed stage: v_d n_p Δt_p equals the arc length of the waypoint
    curve's piece, measured here independently as a 20 000-chord polyline (relative error
    ~1e-9 on this 5 cm piece, against the solver's 1e-8 scaled residual)."""
    points = np.array([robot.tcp_pose(q).translation for q in waypoints])
    curve = waypoint_curve(points)
    phi = np.linspace(curve.x[1], curve.x[2], 20001)
    arc = np.sum(np.linalg.norm(np.diff(curve(phi), axis=0), axis=1))
    assert solved.speed_mps * N_INTERVALS * solved.stage_dt_s[1] == pytest.approx(arc, rel=1e-7)


def test_curvature_bound_values_are_checked():
    with pytest.raises(PlanningError, match="relative must be >= 0"):
        CurvatureBound(relative=-1.0)
    with pytest.raises(PlanningError, match="both 0"):
        CurvatureBound(relative=0.0, allowance_per_m=0.0)
    with pytest.raises(PlanningError, match="must be a CurvatureBound"):
        plan_time_optimal(load_robot("ur5"), np.zeros((2, 6)), curvature_bound=10.0)
    with pytest.raises(PlanningError, match="stage_length must be True or False"):
        plan_time_optimal(load_robot("ur5"), np.zeros((2, 6)), stage_length="yes")
    with pytest.raises(PlanningError, match="speed_band_edges must be True or False"):
        plan_time_optimal(load_robot("ur5"), np.zeros((2, 6)), speed_band_edges=None)


@pytest.mark.slow
def test_curvature_bound_holds_between_the_knots():
    """The UR5 blade weave (44 waypoints, 10 intervals per stage) planned with the default
    ``CurvatureBound``: the TCP path's curvature κ = |v × a| / |v|³, from Pinocchio's classical
    frame acceleration on 20 samples per interval of eq. 12 (the planner checks 10, with CasADi
    kinematics), is within ``BETWEEN_KNOTS`` of the bound wherever the tool moves faster than
    a quarter of v_d (next to the rest ends, where the planner checks from 5 % of v_d, the rows
    hold at the knots and the last interval bends up to 30 % more between them). The rows hold
    it at the knots; between them the quadratic q̈ of eq. 12 can bend the path ~10 % more
    (measured 10 % on the 7-waypoint weave), as q̈ itself exceeds its bound between knots.
    Without the bound the same problem bends several times as sharply."""
    from planners.parts import default_workpiece
    from planners.programs import weave_waypoints

    ur5 = load_robot("ur5")
    q = weave_waypoints(ur5, workpiece=default_workpiece("ur5")).q
    bound = CurvatureBound()
    free = plan_time_optimal(ur5, q)
    bounded = plan_time_optimal(ur5, q, curvature_bound=bound)
    curve = waypoint_curve(np.array([ur5.tcp_pose(qi).translation for qi in q]))
    kappa_max = bound.per_stage(curve, np.array([False, *([True] * (len(q) - 3)), False]))

    def curvature(traj):
        t = traj.dense_times(20)
        sample = traj.sample(t)
        data = ur5.new_data()
        out = np.zeros(t.size)
        for i, (qi, vi, ai) in enumerate(zip(sample.q, sample.qd, sample.qdd, strict=True)):
            pin.forwardKinematics(ur5.model, data, qi, vi, ai)
            pin.updateFramePlacements(ur5.model, data)
            v = pin.getFrameVelocity(ur5.model, data, ur5.tcp_frame_id,
                                     pin.LOCAL_WORLD_ALIGNED).linear
            a = pin.getFrameClassicalAcceleration(ur5.model, data, ur5.tcp_frame_id,
                                                  pin.LOCAL_WORLD_ALIGNED).linear
            speed = np.linalg.norm(v)
            if speed >= 0.25 * traj.speed_mps:
                out[i] = np.linalg.norm(np.cross(v, a)) / speed**3
        stage = np.clip(np.searchsorted(traj.t_grid[traj.waypoint_index], t, "right") - 1,
                        0, traj.n_stages - 1)
        return out, stage

    kappa, stage = curvature(bounded)
    assert np.all(kappa <= BETWEEN_KNOTS * kappa_max[stage])
    assert bounded.max_path_curvature_per_m <= BETWEEN_KNOTS * kappa_max.max()
    kappa_free, _ = curvature(free)
    assert kappa_free.max() > 3.0 * kappa_max.max()
    assert bounded.speed_mps >= 0.9 * free.speed_mps
