"""Time-optimal constant-speed trajectory through joint waypoints, the interior in the path
parameter (docs/path_parameter.md).

The problem is ``plan_time_optimal``'s (rest at both ends, ramp first and last stage with
speed ≤ v_d, constant tool speed v_d on the interior stages, eq. 7 stage lengths, 1 mm tube,
joint limits, torque ≤ ``torque_fraction`` effort, optional curvature bound, min T_f), in
another formulation. With eq. 7 each interior stage has the known length l_p of the waypoint
curve, and with the tool at v_d the time is t = s / v_d on the interior (s the tool's arc
length [m]): the interior joint path is q(s), a C² cubic spline with knots in s, and
q̇ = q' v_d, q̈ = q'' v_d². Constant speed is ‖J_v q'‖ = 1, the acceleration limits read
|q''_j| v_d² ≤ q̈_max,j, and time leaves the interior: its only time variable is v_d. The
variables are scaled to τ = s / v_ref (v_ref the initial guess's speed): q_τ = q' v_ref,
q_ττ = q'' v_ref², u = v_ref / v_d, so q̇ = q_τ / u, q̈ = q_ττ / u². The ramps (rest ↔ v_d)
are a path and a time law each (``planners.trajectory.path_parameter.ramp``): a Bézier joint
path in a ramp parameter σ, C² with the interior at waypoints 1 and N−1, its tube and
curvature rows rows of the path alone, and σ(t) a quintic spline from rest.
Objective (eq. 11): T_f = (L_interior / v_ref) u + Σ_ramps n_r Δt_r, plus a small convex
tie-breaker (``PathParameterOptions.smoothing``). IPOPT (MUMPS) with the exact derivatives
of ``planners.trajectory.nlp_blocks``.

The ramps set v_d, not the interior: on a long program only ``free_interior_stages`` stages
next to each ramp are optimized with it, and the rest of the interior is held on the
arc-length path of the waypoint spline (the initial guess, a C² spline on the knots whose
TCP runs at constant speed by construction): its variables are bounded to their values and
carry no rows, so the NLP's size does not grow with the program. A held stage is freed
where that path breaks a path row (tube, speed band, curvature bound) before the solve, or
where its q̇/q̈ limits would not allow the v_d the free part reached (then solved again, with
u bounded by what the still-held stages allow).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin
from scipy import sparse
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from planners.cartesian_path import piece_arc_lengths
from planners.errors import PlanningError
from planners.robot import ARM_JOINT_NAMES, RobotModel
from planners.trajectory import OptimalTrajectory, distance_to_curve, waypoint_curve
from planners.trajectory.collocation import IpoptProgressCallback, validate_waypoints
from planners.trajectory.dynamics import CasadiDynamics, build_dynamics
from planners.trajectory.nlp_blocks import assemble_nlp, compiler_available, default_cache_dir
from planners.trajectory.path_parameter.blocks import (
    QUARTER_POINTS,
    SPEED_BAND,
    hermite_q,
    interior_blocks,
)
from planners.trajectory.path_parameter.guess import ArcLengthGuess, arc_length_guess, ramp_law
from planners.trajectory.path_parameter.layout import DT_REF_S, Layout, make_layout
from planners.trajectory.path_parameter.options import PathParameterOptions
from planners.trajectory.path_parameter.ramp import bezier, geometry_sigma, ramp_blocks
from planners.trajectory.path_parameter.unpack import unpack_trajectory
from planners.worker_pool import interruptible

_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_SIGMA_RANGE = (-0.5, 1.5)  # foot-point range on a stage's curve piece (extrapolated)
_GUESS_MARGIN = 0.9  # the guess's v_d: this share of the largest its fixed path allows
_U_BOUNDS = (1e-3, 1e3)  # bounds on u = v_ref / v_d
_RAMP_PATH_SAMPLES = 24  # tube and curvature rows per ramp path (fixed σ)
_TUBE_MARGIN = 0.985  # the tube rows hold this share of the tolerance (between them it bulges)
_HELD_SAMPLES = 8  # samples per knot interval of the checks of the held interior path
# the interior is held only where it has more than this many times ``free_interior_stages``
# stages: on a short program the interior itself sets v_d, the held part binds and a second
# solve follows, and one solve of the whole interior took fewer iterations
_HOLD_MIN_RATIO = 4
_DYNAMICS: dict[int, tuple[RobotModel, CasadiDynamics]] = {}


@dataclass(frozen=True)
class _Problem:
    """What the solve and the unpacking need."""

    robot: RobotModel
    dyn: CasadiDynamics
    waypoints: np.ndarray
    curve: CubicSpline
    layout: Layout
    stage_lengths_m: np.ndarray
    tau_max: np.ndarray
    options: PathParameterOptions


def plan_path_parameter(robot: RobotModel, waypoints_q: np.ndarray, *,
                        options: PathParameterOptions | None = None,
                        progress: Callable[[str], None] | None = None) -> OptimalTrajectory:
    """Minimum-time trajectory through ``waypoints_q`` (N+1, nq) [rad], N ≥ 3, at one constant
    tool speed v_d on the interior stages (``plan_time_optimal``'s problem, module docstring).

    Args:
        robot: the arm and tool; joint limits and ``robot.acceleration_limits`` apply.
        waypoints_q: joint waypoints q_d^0 … q_d^N inside the joint limits, passed exactly.
        options: ``PathParameterOptions`` (``None``: the defaults, curvature bound on).
        progress: receives a line (iteration, objective, elapsed) at IPOPT's first iteration
            and then about every second, as ``plan_time_optimal``'s; ``None``: silent.

    Returns:
        An ``OptimalTrajectory`` (world frame, SI units) whose grid is the ramps' time grids
        and the interior knots mapped to t = t_1 + (s − s_1) / v_d; its eq. 12 interpolant
        reproduces the interior spline exactly.

    Raises:
        PlanningError: bad input (before any solve), or IPOPT's failure (with its status).
    """
    t_start = time.perf_counter()
    options = PathParameterOptions() if options is None else options
    if not isinstance(options, PathParameterOptions):
        raise PlanningError(f"options must be a PathParameterOptions, got {options!r}")
    problem = _make_problem(robot, waypoints_q, options)
    n_stages = problem.layout.knot_stage[-1] + 1
    width = options.free_interior_stages
    hold = width is not None and n_stages > _HOLD_MIN_RATIO * width
    x0, v0 = _initial_point(problem, hold)
    if not hold:
        free = np.ones(n_stages, dtype=bool)
    else:
        free = _window_stages(n_stages, width)
        free |= _held_path_failures(problem, x0, v0)
    solves = [_solve(problem, x0, v0, free, None, t_start, progress)]
    if not free.all():  # the held stages must allow the v_d the free part reached
        speed = v0 / solves[-1].x[problem.layout.u]
        bound = _held_stage_speed_bounds(problem, x0, v0)
        binding = ~free & (bound < speed)
        if binding.any():
            free |= _dilate(binding)
            solves.append(_solve(problem, solves[-1].x, v0, free, bound, t_start, progress))
    last = solves[-1]
    solve_s = sum(r.solve_s for r in solves)
    return unpack_trajectory(problem, last.x, v0, last.status,
                             sum(r.iterations for r in solves), solve_s,
                             time.perf_counter() - t_start - solve_s, last.n_constraints,
                             len(solves))


@dataclass(frozen=True)
class _Solve:
    """One IPOPT solve: its solution, status, iterations, wall time [s] and row count."""

    x: np.ndarray
    status: str
    iterations: int
    solve_s: float
    n_constraints: int


def _solve(problem: _Problem, x_start: np.ndarray, v0: float, free: np.ndarray,
           stage_bounds: np.ndarray | None, t_start: float,
           progress: Callable[[str], None] | None) -> _Solve:
    """One IPOPT solve with the interior stages ``free`` (mask) optimized and the others held
    at ``x_start``; ``stage_bounds``: (stages,) the tool speed [m/s] each held stage allows
    (bounds u), ``None``: not bounded."""
    options, layout = problem.options, problem.layout
    knot_free, interval_free = _free_knots(layout, free)
    blocks = _blocks(problem, x_start, v0, (knot_free, interval_free))
    cache = options.jit_cache
    cache_dir = default_cache_dir() if cache is True else None if cache is False else cache
    jit = compiler_available() if options.jit is None else options.jit
    weights = np.zeros(layout.n_variables)
    weights[layout.u] = problem.stage_lengths_m[1:-1].sum() / v0  # eq. 11: L_int / v_d …
    weights[layout.ramp_dt] = DT_REF_S * options.ramp_intervals  # … + the ramps' n_r Δt_r
    nlp = assemble_nlp(layout.n_variables, weights, blocks, jit, cache_dir)
    nlp_problem, nlp_options = _with_smoothing(nlp, _smoothing_matrix(problem, x_start, v0))
    lbx, ubx = _bounds(problem)
    held = np.setdiff1d(np.arange(layout.n_knots), knot_free)
    for idx in (layout.knot_q, layout.knot_qs, layout.knot_qss):
        lbx[idx[:, held]] = ubx[idx[:, held]] = x_start[idx[:, held]]
    if stage_bounds is not None and (~free).any():
        lbx[layout.u] = max(lbx[layout.u], v0 / float(stage_bounds[~free].min()))
    solver_options = {**_ipopt_options(options), **nlp_options}
    reporter = None if progress is None else IpoptProgressCallback(
        layout.n_variables, int(nlp.lbg.size), 1, t_start, progress)
    if reporter is not None:
        solver_options["iteration_callback"] = reporter
    solver = ca.nlpsol("path_parameter", "ipopt", nlp_problem, solver_options)
    t_solve = time.perf_counter()
    with interruptible() as interrupt:
        sol = solver(x0=np.clip(x_start, lbx, ubx), lbx=lbx, ubx=ubx, lbg=nlp.lbg,
                     ubg=nlp.ubg)
    solve_s = time.perf_counter() - t_solve
    stats = solver.stats()
    status = str(stats["return_status"])
    if interrupt.interrupted:  # CasADi turned Ctrl-C into NonIpopt_Exception_Thrown
        raise KeyboardInterrupt
    if status not in _SUCCESS:
        raise PlanningError(f"IPOPT failed with status {status} after "
                            f"{int(stats['iter_count'])} iterations")
    return _Solve(np.asarray(sol["x"]).ravel(), status, int(stats["iter_count"]), solve_s,
                  int(nlp.lbg.size))


def _window_stages(n_stages: int, width: int) -> np.ndarray:
    """(stages,) mask: the ``width`` interior stages at each end (next to the ramps)."""
    free = np.zeros(n_stages, dtype=bool)
    free[:width] = free[-width:] = True
    return free


def _dilate(mask: np.ndarray) -> np.ndarray:
    """``mask`` with each True stage's neighbours set."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    return out


def _free_knots(layout: Layout, free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knot indices of the ``free`` stages but the knots they share with a held stage, and
    the free stages' intervals (they carry rows). A shared knot stays held: its held
    interval would fix its q' and q'' anyway, and its rows would repeat the spline rows
    (a rank-deficient Jacobian)."""
    stage_free = free[layout.knot_stage]
    knot = np.ones(layout.n_knots, dtype=bool)
    knot[:-1] &= stage_free
    knot[1:] &= stage_free
    return np.flatnonzero(knot), np.flatnonzero(stage_free)


def _held_path(problem: _Problem, x0: np.ndarray, v0: float,
               samples: int = _HELD_SAMPLES) -> tuple[np.ndarray, CubicHermiteSpline, np.ndarray]:
    """The initial interior path q(s) (``x0``'s knot spline: cubic Hermite in (q, q'), C² by
    the spline rows) and ``samples`` points s [m] per knot interval with their interval
    index."""
    layout = problem.layout
    path = CubicHermiteSpline(layout.knot_s, x0[layout.knot_q].T, x0[layout.knot_qs].T / v0)
    h = layout.knot_h
    s = (layout.knot_s[:-1, None] + h[:, None] * (np.arange(samples) + 0.5) / samples).ravel()
    return np.repeat(np.arange(h.size), samples), path, s


def _held_path_failures(problem: _Problem, x0: np.ndarray, v0: float) -> np.ndarray:
    """(stages,) mask of the interior stages where the initial path breaks a path row of the
    NLP (tube, speed band, curvature bound) on dense samples: they cannot be held."""
    interval, path, s = _held_path(problem, x0, v0)
    q, d, dd = path(s).T, path(s, 1).T, path(s, 2).T
    m = s.size
    points, _, ps = (np.asarray(v) for v in problem.dyn.tcp.map(m)(q, d))
    pss = np.asarray(problem.dyn.tcp_acceleration.map(m)(q, d, dd))
    speed = np.linalg.norm(ps, axis=0)  # ‖J_v q'‖, 1 on an arc-length path
    kappa = np.linalg.norm(np.cross(ps.T, pss.T), axis=1) / speed**3
    stage = problem.layout.knot_stage[interval]
    opts = problem.options
    bad = distance_to_curve(problem.curve, points.T) > _TUBE_MARGIN * opts.path_tolerance_m
    bad |= np.abs(speed - 1.0) > SPEED_BAND
    if opts.curvature_bound is not None:
        flags = np.ones(len(problem.stage_lengths_m), dtype=bool)
        flags[[0, -1]] = False
        bad |= kappa > opts.curvature_bound.per_stage(problem.curve, flags)[stage + 1]
    out = np.zeros(problem.layout.knot_stage[-1] + 1, dtype=bool)
    out[np.unique(stage[bad])] = True
    return out


def _held_stage_speed_bounds(problem: _Problem, x0: np.ndarray, v0: float) -> np.ndarray:
    """(stages,) the largest v_d [m/s] each interior stage allows on the initial path:
    |q''_j| v_d² ≤ q̈_max,j at its knots (q'' is linear in s) and |q'_j| v_d ≤ q̇_max,j on
    dense samples."""
    layout, robot = problem.layout, problem.robot
    qss = x0[layout.knot_qss] / v0**2
    stage = layout.knot_stage
    acc = np.max(np.abs(qss) / robot.acceleration_limits[:, None], axis=0)  # (K,)
    per_interval = np.maximum(acc[:-1], acc[1:])
    interval, path, s = _held_path(problem, x0, v0)
    vel = np.max(np.abs(path(s, 1)) / robot.velocity_limits, axis=1)
    out = np.full(stage[-1] + 1, np.inf)
    np.minimum.at(out, stage, 1.0 / np.sqrt(np.maximum(per_interval, 1e-300)))
    np.minimum.at(out, stage[interval], 1.0 / np.maximum(vel, 1e-300))
    return out


def _smoothing_matrix(problem: _Problem, x0: np.ndarray, v0: float) -> sparse.csr_matrix:
    """A with ‖A x‖² = ε T_0 (R_interior + R_ramps): R_interior = Σ_k (h_k / L) Σ_j
    (q_ττ,kj / q̈_max,j)² (q_ττ: q̈ at v_ref, h_k the knot's share of the interior length L),
    R_ramps the mean over the ramp paths' second differences Δ²P of
    Σ_j (d (d − 1) Δ²P_j (v_ref / l)² / q̈_max,j)² (≈ q̈ of the path's curvature at v_ref)
    (ε = ``options.smoothing``, T_0 the guess's T_f). A strictly convex tie-breaker: minimum
    time alone leaves the joint path free wherever no limit binds."""
    layout, opts = problem.layout, problem.options
    acc = problem.robot.acceleration_limits
    n, k = problem.robot.nq, layout.n_knots
    weights = layout.knot_h
    t0 = problem.stage_lengths_m[1:-1].sum() / v0 + float(
        DT_REF_S * opts.ramp_intervals * x0[layout.ramp_dt].sum())
    scale = opts.smoothing * t0
    rows, cols, vals = [], [], []
    knot_weight = np.concatenate([weights[:1], weights[:-1] + weights[1:], weights[-1:]]) / 2.0
    for j in range(n):  # Σ_k (h-weighted) (q_ττ,kj / q̈_max,j)²
        rows.append(j * k + np.arange(k))
        cols.append(layout.knot_qss[j])
        vals.append(np.sqrt(scale * knot_weight / weights.sum()) / acc[j])
    base = n * k
    d = layout.ramp_control[0].shape[1] - 1
    for r in range(2):  # Q'' σ̇² ≈ d (d − 1) Δ²P (v_ref / l)², mean over the Δ²P of both ramps
        length = problem.stage_lengths_m[0 if r == 0 else -1]
        c = np.sqrt(scale / (2 * (d - 1))) * d * (d - 1) * (v0 / length) ** 2 / acc
        control = layout.ramp_control[r]
        for i in range(d - 1):
            for j in range(n):
                rows.append(np.full(3, base + j))
                cols.append(control[j, i:i + 3])
                vals.append(c[j] * np.array([1.0, -2.0, 1.0]))
            base += n
    return sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(base, layout.n_variables))


def _with_smoothing(nlp, a: sparse.csr_matrix) -> tuple[dict, dict]:
    """``nlp``'s problem with ‖A x‖² added to the objective, and its Hessian function with
    λ_f 2 AᵀA added (upper triangle, as ``assemble_nlp``'s)."""
    a_dm = _to_dm(a)
    hess_q = _to_dm(sparse.triu(2.0 * (a.T @ a)).tocsc())
    x = nlp.problem["x"]
    problem = {**nlp.problem, "f": nlp.problem["f"] + ca.sumsqr(ca.mtimes(a_dm, x))}
    old = nlp.options["hess_lag"]
    p, lam_f = ca.MX.sym("p", 0), ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", old.size1_in(3))
    hess = old(x, p, lam_f, lam_g) + lam_f * hess_q
    options = {**nlp.options, "hess_lag": ca.Function(
        "nlp_hess_l", [x, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"],
        ["hess_gamma_x_x"])}
    return problem, options


def _to_dm(m: sparse.spmatrix) -> ca.DM:
    """A SciPy sparse matrix as a CasADi DM of the same sparsity."""
    csc = sparse.csc_matrix(m)
    csc.sort_indices()
    sp = ca.Sparsity(csc.shape[0], csc.shape[1], csc.indptr.tolist(), csc.indices.tolist())
    return ca.DM(sp, csc.data)


def _dynamics(robot: RobotModel) -> CasadiDynamics:
    """``build_dynamics`` of ``robot``, built once per robot object."""
    entry = _DYNAMICS.get(id(robot))
    if entry is None or entry[0] is not robot:
        entry = (robot, build_dynamics(robot.model, robot.tcp_frame_id))
        _DYNAMICS[id(robot)] = entry
    return entry[1]


def _make_problem(robot: RobotModel, waypoints_q: np.ndarray,
                  options: PathParameterOptions) -> _Problem:
    """Checked input, the waypoint curve, its stage lengths l_p and the variable layout."""
    if not isinstance(robot, RobotModel):
        raise PlanningError(f"robot must be a RobotModel, got {type(robot).__name__}")
    waypoints = validate_waypoints(robot, waypoints_q)
    if waypoints.shape[0] < 4:
        raise PlanningError(f"plan_path_parameter needs >= 4 waypoints (a ramp stage at each "
                            f"end and >= 1 constant-speed stage), got {waypoints.shape[0]}")
    tau_max = options.torque_fraction * robot.effort_limits
    data = robot.new_data()
    for i in (0, len(waypoints) - 1):  # eq. 4 as resolved: at rest u = g(q)
        gravity = pin.computeGeneralizedGravity(robot.model, data, waypoints[i])
        over = np.flatnonzero(np.abs(gravity) > tau_max)
        if over.size:
            j = int(over[0])
            raise PlanningError(f"infeasible: at rest at waypoint {i} joint "
                                f"{ARM_JOINT_NAMES[j]} holds {abs(gravity[j]):.2f} N m of "
                                f"gravity torque, above {tau_max[j]:.2f} N m")
    dyn = _dynamics(robot)
    points = np.array([robot.tcp_pose(q, data).translation for q in waypoints])
    curve = waypoint_curve(points)
    lengths = piece_arc_lengths(curve)
    waypoint_s = np.concatenate([[0.0], np.cumsum(lengths)])
    layout = make_layout(robot.nq, waypoint_s, options.intervals_per_stage,
                         options.ramp_intervals, options.ramp_degree)
    return _Problem(robot, dyn, waypoints, curve, layout, lengths, tau_max, options)


def _initial_point(problem: _Problem, knot_spline: bool) -> tuple[np.ndarray, float]:
    """x0 and its v_d [m/s]: the arc-length joint path of the waypoint spline
    (``arc_length_guess``; ``knot_spline``: re-interpolated on the knots,
    ``_knot_spline_guess``, as a held part of the interior needs) at the largest v_d its q̈
    and q̇ limits allow (× ``_GUESS_MARGIN``), the ramps on it with ``ramp_law``."""
    robot, layout, n = problem.robot, problem.layout, problem.robot.nq
    points = problem.curve(problem.curve.x)
    guess = arc_length_guess(problem.dyn.tcp, problem.waypoints, points,
                             problem.stage_lengths_m)
    if knot_spline:
        guess = _knot_spline_guess(guess, layout)
    spline, s = guess.spline, layout.knot_s
    acc, vel = robot.acceleration_limits, robot.velocity_limits
    worst = max(np.max(np.abs(spline(s, 2)) / acc), 1e-12)  # |q''| v² ≤ q̈_max
    v0 = min(1.0 / np.sqrt(worst), float(np.min(vel / np.maximum(np.abs(spline(s, 1)),
                                                                  1e-12))))
    tau = np.linspace(0.0, 1.0, 41)
    for r in range(2):  # the ramp law's q̈ at v = 1, scaled by v²
        z = _ramp_states(guess, problem.stage_lengths_m, r, tau, 1.0)
        v0 = min(v0, 1.0 / np.sqrt(max(np.max(np.abs(z[2 * n:]) / acc[:, None]), 1e-12)))
    v0 *= _GUESS_MARGIN
    x0 = np.zeros(layout.n_variables)
    x0[layout.knot_q] = spline(s).T
    x0[layout.knot_qs] = v0 * spline(s, 1).T  # q_τ = q' v_ref (τ = s / v_ref)
    x0[layout.knot_qss] = v0**2 * spline(s, 2).T
    m = problem.options.ramp_intervals
    for r in range(2):
        length = problem.stage_lengths_m[0 if r == 0 else -1]
        x0[layout.ramp_control[r]] = _ramp_control_guess(problem, guess, x0, v0, r)
        duration = 2.0 * length / v0  # the ramp law's T = 2 l / v
        f, d1, d2 = ramp_law(np.arange(m + 1) / m, True)
        x0[layout.ramp_grid[r]] = np.vstack([f, d1 / duration, d2 / duration**2])  # σ, σ̇, σ̈
        x0[layout.ramp_dt[r]] = duration / m / DT_REF_S
    x0[layout.u] = 1.0  # u = v_ref / v_d
    return x0, v0


def _ramp_control_guess(problem: _Problem, guess: ArcLengthGuess, x0: np.ndarray, v0: float,
                        ramp: int, samples: int = 41) -> np.ndarray:
    """(n, d + 1) control points of ramp ``ramp``'s Bézier path: the waypoints at its ends,
    P_{d−1} and P_{d−2} from ``x0``'s junction knot (q', q''), the others a least-squares fit
    to the guess path on the stage (σ = 0 at rest)."""
    layout, wp = problem.layout, problem.waypoints
    d = layout.ramp_control[ramp].shape[1] - 1
    length = problem.stage_lengths_m[0 if ramp == 0 else -1]
    knot, sign = (0, 1.0) if ramp == 0 else (-1, -1.0)
    scale = sign * length / v0  # Q' = ± l q' = ± (l / v_ref) q_τ, Q'' = l² q''
    end_d, end_dd = scale * x0[layout.knot_qs[:, knot]], scale**2 * x0[layout.knot_qss[:, knot]]
    control = np.zeros((problem.robot.nq, d + 1))
    control[:, 0], control[:, d] = (wp[0], wp[1]) if ramp == 0 else (wp[-1], wp[-2])
    control[:, d - 1] = control[:, d] - end_d / d
    control[:, d - 2] = end_dd / (d * (d - 1)) + 2.0 * control[:, d - 1] - control[:, d]
    sigma = np.linspace(0.0, 1.0, samples)
    s = guess.waypoint_s[0] + sigma * length if ramp == 0 else \
        guess.waypoint_s[-1] - sigma * length
    basis = bezier(np.eye(d + 1), sigma)[0].T  # (samples, d + 1) Bernstein values
    free = np.arange(1, d - 2)
    fixed = np.setdiff1d(np.arange(d + 1), free)
    target = guess.spline(s) - basis[:, fixed] @ control[:, fixed].T
    control[:, free] = np.linalg.lstsq(basis[:, free], target, rcond=None)[0].T
    return control


def _knot_spline_guess(guess: ArcLengthGuess, layout: Layout) -> ArcLengthGuess:
    """``guess`` re-interpolated by a C² cubic spline whose knots are the interior's knots
    (and as many per ramp stage): on the interior its q, q', q'' satisfy the NLP's spline
    rows (a stage held at the guess is a valid part of the interior spline), and the ramps
    end on the interior's q' and q''."""
    ws, m = guess.waypoint_s, layout.knot_h.size // max(layout.knot_stage[-1] + 1, 1)
    s = np.concatenate([np.linspace(ws[0], ws[1], m + 1)[:-1], layout.knot_s,
                        np.linspace(ws[-2], ws[-1], m + 1)[1:]])
    return ArcLengthGuess(CubicSpline(s, guess.spline(s)), ws)


def _ramp_states(guess: ArcLengthGuess, lengths: np.ndarray, ramp: int, tau: np.ndarray,
                 speed: float) -> np.ndarray:
    """(3n, len(tau)) q, q̇, q̈ of ramp ``ramp`` on the guess path at normalised times ``tau``
    of the ``ramp_law`` reaching ``speed`` [m/s]."""
    length = lengths[0] if ramp == 0 else lengths[-1]
    start = guess.waypoint_s[0] if ramp == 0 else guess.waypoint_s[-2]
    f, d1, d2 = ramp_law(tau, ramp == 0)
    s, s_dot, s_ddot = start + length * f, speed * d1 / 2.0, speed**2 * d2 / (4.0 * length)
    q, qs, qss = guess.spline(s), guess.spline(s, 1), guess.spline(s, 2)
    qd = qs * s_dot[:, None]
    qdd = qss * s_dot[:, None] ** 2 + qs * s_ddot[:, None]
    return np.vstack([q.T, qd.T, qdd.T])


def _blocks(problem: _Problem, x0: np.ndarray, v0: float,
            free: tuple[np.ndarray, np.ndarray]) -> list:
    """All constraint blocks, tube foot points from the TCP positions of ``x0``; the
    interior's on the knots and intervals ``free`` (``interior_blocks``)."""
    layout, dyn, robot, curve = problem.layout, problem.dyn, problem.robot, problem.curve
    opts = problem.options
    q_knot = x0[layout.knot_q]
    qm = 0.5 * (q_knot[:, :-1] + q_knot[:, 1:]) + layout.knot_h / v0 * (
        x0[layout.knot_qs][:, :-1] - x0[layout.knot_qs][:, 1:]) / 8.0
    stage_knot = np.concatenate([layout.knot_stage, layout.knot_stage[-1:]]) + 1
    last = len(problem.stage_lengths_m) - 1
    tube_knot = _tube_params(dyn, curve, q_knot, stage_knot, opts.path_tolerance_m, last)
    tube_mid = _tube_params(dyn, curve, qm, layout.knot_stage + 1, opts.path_tolerance_m, last)
    qs_knot = x0[layout.knot_qs]
    tube_quarter = np.vstack([_tube_params(dyn, curve, hermite_q(
        q_knot[:, :-1], qs_knot[:, :-1], q_knot[:, 1:], qs_knot[:, 1:], layout.knot_h / v0, f),
        layout.knot_stage + 1, opts.path_tolerance_m, last) for f in QUARTER_POINTS])
    sigma = geometry_sigma(_RAMP_PATH_SAMPLES)
    tube_ramp = tuple(_tube_params(dyn, curve, bezier(x0[layout.ramp_control[r]], sigma)[0],
                                   np.full(sigma.size, 0 if r == 0 else last),
                                   opts.path_tolerance_m, last) for r in range(2))
    flags = np.ones(last + 1, dtype=bool)
    flags[[0, -1]] = False
    kappa = (opts.curvature_bound.per_stage(curve, flags) if opts.curvature_bound is not None
             else np.full(last + 1, np.inf))
    return (interior_blocks(dyn, layout, (tube_knot, tube_mid, tube_quarter),
                            kappa[layout.knot_stage + 1] ** 2, robot.acceleration_limits,
                            robot.velocity_limits, v0, free)
            + ramp_blocks(dyn, layout, tube_ramp, (kappa[0], kappa[-1]),
                          (problem.stage_lengths_m[0], problem.stage_lengths_m[-1]),
                          problem.tau_max, robot.effort_limits, robot.acceleration_limits,
                          robot.velocity_limits, v0))


def _tube_params(dyn: CasadiDynamics, curve: CubicSpline, q: np.ndarray, stage: np.ndarray,
                 tolerance_m: float, last: int) -> np.ndarray:
    """(16, P) tube parameters of joint positions ``q`` (n, P) on curve pieces ``stage``:
    foot parameter σ_0 (dense search), the piece's coefficients, σ range, 1 / tol²."""
    points = np.asarray(dyn.tcp.map(q.shape[1])(q, np.zeros_like(q))[0]).T
    sigma = np.linspace(_SIGMA_RANGE[0], _SIGMA_RANGE[1], 201)
    knots, length = curve.x[:-1], np.diff(curve.x)
    phi = knots[stage][:, None] + sigma[None, :] * length[stage][:, None]
    c = curve(phi.ravel(), extrapolate=True).reshape(len(stage), sigma.size, 3)
    sig0 = sigma[np.argmin(np.sum((c - points[:, None, :]) ** 2, axis=2), axis=1)]
    coef = curve.c  # (4, N, 3), highest power first in φ − φ_p
    powers = np.stack([coef[3], coef[2] * length[:, None], coef[1] * length[:, None] ** 2,
                       coef[0] * length[:, None] ** 3], axis=2)  # (N, 3, 4): σ^0 … σ^3
    pieces = powers.transpose(0, 2, 1).reshape(len(length), 12).T  # column-major (3, 4)
    ranges = np.tile(np.array(_SIGMA_RANGE)[:, None], (1, len(stage)))
    ranges[0, stage == 0] = 0.0
    ranges[1, stage == last] = 1.0
    return np.vstack([sig0[None, :], pieces[:, stage], ranges,
                      np.full((1, len(stage)), 1.0 / (_TUBE_MARGIN * tolerance_m) ** 2)])


def _bounds(problem: _Problem) -> tuple[np.ndarray, np.ndarray]:
    """Variable bounds: joint limits, waypoints (eq. 8), rest at both ends (eq. 4), Δt, w."""
    layout, robot, wp = problem.layout, problem.robot, problem.waypoints
    lbx, ubx = np.full(layout.n_variables, -np.inf), np.full(layout.n_variables, np.inf)
    lbx[layout.knot_q] = robot.position_lower[:, None]
    ubx[layout.knot_q] = robot.position_upper[:, None]
    lbx[layout.knot_q[:, layout.waypoint_knot]] = wp[1:-1].T
    ubx[layout.knot_q[:, layout.waypoint_knot]] = wp[1:-1].T
    for r in range(2):
        control = layout.ramp_control[r]  # the path lies in its control points' hull
        lbx[control], ubx[control] = robot.position_lower[:, None], robot.position_upper[:, None]
        rest, junction = (wp[0], wp[1]) if r == 0 else (wp[-1], wp[-2])
        lbx[control[:, 0]] = ubx[control[:, 0]] = rest
        lbx[control[:, -1]] = ubx[control[:, -1]] = junction
        grid = layout.ramp_grid[r]
        lbx[grid[0]], ubx[grid[0]] = 0.0, 1.0  # σ
        lbx[grid[1]] = 0.0  # σ̇ ≥ 0: the tool never goes back
        lbx[grid[:, 0]] = ubx[grid[:, 0]] = 0.0  # rest (eq. 4): σ = σ̇ = σ̈ = 0
        lbx[grid[0, -1]] = ubx[grid[0, -1]] = 1.0  # the junction, at constant speed: σ̈ = 0
        lbx[grid[2, -1]] = ubx[grid[2, -1]] = 0.0
    lo, hi = problem.options.dt_bounds_s
    lbx[layout.ramp_dt], ubx[layout.ramp_dt] = lo / DT_REF_S, hi / DT_REF_S
    lbx[layout.u], ubx[layout.u] = _U_BOUNDS
    return lbx, ubx


def _ipopt_options(options: PathParameterOptions) -> dict:
    """IPOPT with MUMPS, the settings of ``plan_time_optimal``."""
    return {
        "ipopt.linear_solver": "mumps",
        "ipopt.mumps_pivot_order": 2,  # AMF
        "ipopt.mumps_mem_percent": 50,
        "ipopt.hessian_approximation": "exact",
        "ipopt.tol": options.tolerance,
        "ipopt.constr_viol_tol": options.tolerance,
        "ipopt.max_iter": options.max_iterations,
        "ipopt.mu_strategy": "adaptive",
        "ipopt.print_level": 5 if options.verbose else 0,
        "ipopt.sb": "yes",
        "print_time": options.verbose,
    }
