"""Multi-stage time-optimal trajectory through joint waypoints (docs/paper.md §2, Sec. 3).

Formulation (choices where the paper is ambiguous are parameters of ``plan_time_optimal``):

- **Inverse-dynamics form.** Variables at every grid point and midpoint are q, q̇, q̈; the
  torque u = RNEA(q, q̇, q̈) (eq. 1) is an expression bounded by ``torque_fraction`` of the URDF
  effort. With X = [q; q̇] the collocation right-hand side F = [q̇; q̈] is linear in the
  variables, so the Simpson defects (eq. 3) and the Hermite midpoint condition are bilinear
  (in h and F) and all nonlinearity sits in the torque bound and the kinematics. The paper's
  forward-dynamics form with u piecewise linear is the same trajectory class only
  approximately (its q̈ = H⁻¹(u − C q̇ − g) is not quadratic within an interval); the
  inverse-dynamics form is better conditioned (no H⁻¹), and it represents q̈ exactly as the
  quadratic that eq. 12 implies. q, q̇ and q̈ are bounded at grid points (eq. 10) and at
  midpoints (variables too). Torques are bounded at grid points (eq. 10); at midpoints they
  are checked after the solve, and if one exceeds its bound the problem is solved again from
  that solution with the midpoint torques bounded too (``midpoint_torque="on-violation"``: a
  lazy constraint; torque rarely binds, acceleration limits do, and the midpoint torque rows
  are ~1/4 of the solve time on the 44-waypoint UR10 problem).
- **Multi-stage grid.** Stage p (waypoint p → p+1) has ``n_p`` intervals of Δt_p ∈ ``dt_bounds_s``
  (paper: 10, [1e-4, 0.2] s). Stages share their boundary node (continuity of q, q̇, q̈ and u,
  eq. 9) and that node is fixed to the waypoint (eq. 8): every waypoint is passed exactly.
- **Rest at the ends (eq. 4).** u = 0 is impossible under gravity, so rest means q̇ = q̈ = 0 at
  t = 0 and t = T_f; the end torques are the gravity torques (bounded like all others).
- **Constant speed (eqs. 5, 7, 9).** One decision variable v_d. With ``ramp_end_stages=True``
  (default) the first and last stage are speed-up / slow-down stages with ‖J_v q̇‖ ≤ v_d at
  their grid points, and ‖J_v q̇‖ = v_d is imposed at every grid point of the interior stages,
  boundary nodes included. With ``ramp_end_stages=False`` (the strict reading) the equality holds
  at every grid point except the two rest nodes. The constraints are written squared,
  ‖J_v q̇‖² − v_d² (smooth at q̇ = 0).
- **Stage length (eq. 7)** l_p = v_d n_p Δt_p on every constant-speed stage, l_p the arc
  length of the waypoint curve's piece p (eq. 6's chord sum is the discrete stand-in for it;
  ``stage_length=True``, default). Without it the 1 mm tolerance tube leaves each stage's path
  length free, and the minimum-time solution redistributes length between stages (up to 3 %
  longer on the stages whose joint motion is hardest, shorter on the others: the same v_d then
  buys those joints more time) with a corner at every waypoint where a detour starts or ends:
  a curvature far above the part's, for a few per cent more v_d (docs/paper.md §2, "Why the
  optimal path has corners"; measured: docs/planner.md, ``bench_smooth_path.py``). On the end
  stages it does not apply (the speed there is below v_d).
- **Between the knots (beyond the paper; ``between_knots=True``, default).** Eq. 12's q̈ is
  the quadratic through q̈_k, q̈_{k+½}, q̈_{k+1}; bounded at those three only it bulges past
  its bound between them (by up to a quarter on the blade plans: docs/planner.md, "The task
  cases"). Linear rows bound it at
  τ = h/6, h/3, 2h/3, 5h/6 too, which holds |q̈| ≤ (1 + 1/24) q̈_max on the whole interval.
  Likewise the tool speed, = v_d at the knots, strays between them (a few per cent on the
  UR10 blade plan, docs/planner.md; most where a stage or run of constant-speed stages begins
  or ends); on the
  first and last interval of each stage and the first and last three of each run, it is held
  within ±0.5 % of v_d at τ = h/6 … 5h/6 (band rows); where an interval elsewhere strays
  over 1 % on dense samples, every constant-speed interval gets the rows in one re-solve
  (lazy, as below; adding only the strays chased new ones over several re-solves on the
  raster programs): a spread under 2 %.
  The rows cost solve time (more iterations, each dearer) and a little v_d (measured:
  docs/planner.md, "The task cases" and "What the bounds between the knots cost",
  ``bench_planner.py [--knots-only]``).
- **Path curvature (beyond the paper).** κ = ‖v × a‖ / ‖v‖³ of the TCP path (v = J_v q̇,
  a = J_v q̈ + J̇_v q̇) is bounded by ``curvature_bound`` (per stage: a multiple of the waypoint
  curve's own curvature there plus an allowance), written ‖v × a‖² ≤ κ_max² ‖v‖⁶. Like the
  midpoint torques it is a lazy constraint: after a solve the curvature is checked on dense
  samples of eq. 12, rows are added (grid points and midpoints) on the intervals over the bound
  and the problem is solved again from the solution, multipliers included, until no interval
  without rows is over (at most ``_MAX_SOLVES`` solves). Between the knots the curvature may exceed
  the bound (by up to ~10 % on the blade plans, as q̈ exceeds its bound between knots);
  ``OptimalTrajectory.max_path_curvature_per_m`` reports the dense maximum. Stage length alone
  leaves wiggles of up to ~40 1/m within the tube.
- **Path tolerance (beyond the paper).** Between waypoints the optimizer reshapes the TCP path.
  With ``path_tolerance_m`` (default 1 mm, ``None`` disables) the TCP at every grid point and
  midpoint must lie within the tolerance of the waypoint curve: the cubic spline through the
  waypoints' TCP positions (chord-length parameter, as in §3). The distance is measured to
  c_p(σ̂), σ̂ one Gauss–Newton foot-point step on the stage's spline piece from the foot point of
  the initial guess, clamped at the path ends (no overshoot past the first or last waypoint).
  Any curve point is at least as far as the true foot point, so the constraint is conservative.
  Tool orientation between waypoints is not constrained (as in the paper).
- **Objective (eq. 11)** min T_f = Σ_p n_p Δt_p.
- **Initial guess (Sec. 7).** Clamped cubic spline (zero end velocity) through the waypoints,
  knot times ∝ the TCP chord lengths (twice that on the first and last stage, which start and
  end at rest) and then scaled uniformly so that it respects the q̇, q̈ and
  torque limits; Hermite–Simpson is exact on a cubic, so the guess satisfies every defect.
  v_d starts at the guess's mean TCP speed on the speed-constrained and ramp points.

Derivatives are exact (CasADi, first and second order); IPOPT with MUMPS. The NLP is an MX
graph of a handful of SX functions ``map``-ed over all intervals and points.
"""

from __future__ import annotations

import contextlib
import ctypes
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline

from planners.cartesian_path import piece_arc_lengths
from planners.errors import PlanningError
from planners.robot import ARM_JOINT_NAMES, RobotModel
from planners.trajectory import (
    OptimalTrajectory,
    SolverStats,
    SolverWarmStart,
    distance_to_curve,
    hermite_simpson_cubic,
    waypoint_curve,
)
from planners.trajectory.dynamics import CasadiDynamics, build_dynamics
from planners.trajectory.nlp_blocks import (
    BlockNlp,
    ConstraintBlock,
    assemble_nlp,
    compiler_available,
    default_cache_dir,
    match_anchors,
)
from planners.worker_pool import interruptible

DT_BOUNDS_S = (1e-4, 0.2)  # paper's bounds on Δt_p [s]
DEFAULT_TORQUE_FRACTION = 0.7  # usable share of the URDF effort limits (paper: 0.7)
_CURVATURE_SAMPLES = 10  # dense samples per interval of the curvature check
_CURVATURE_SLACK = 0.02  # relative excess of the dense curvature that adds rows
_CURVATURE_MIN_SPEED = 0.05  # the check skips samples slower than this fraction of v_d
_MAX_SOLVES = 4  # lazy rounds (midpoint torque, curvature, speed band) before giving up
SIGMA_RANGE = (-0.5, 1.5)  # foot-point range on an interior stage's curve piece (extrapolated)
_DT_REF_S = 0.01  # Δt variables are scaled by this (the paper's initial Δt)
_JIT_MIN_GRID = 200  # without the cache, automatic jit pays for its compile time on large grids
_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
MIDPOINT_TORQUE_MODES = ("on-violation", "always")
_MIDPOINT_TORQUE_SLACK = 1e-6  # relative excess of a midpoint torque that triggers the re-solve
ACCELERATION_SAMPLES = (1 / 6, 1 / 3, 2 / 3, 5 / 6)  # q̈ rows between knots (τ / h)
_SPEED_BAND = 0.005  # half-width of the speed band between knots, relative to v_d
_SPEED_BAND_SAMPLES = (1 / 6, 1 / 3, 1 / 2, 2 / 3, 5 / 6)  # where the band is imposed (τ / h)
_SPEED_BAND_CHECK = 0.01  # dense |speed / v_d − 1| of an interval that adds band rows to it


@dataclass(frozen=True)
class CurvatureBound:
    """Bound on the TCP path's curvature [1/m]: on each run of stages (consecutive stages that
    are all constant-speed, or all not: a raster's passes and its turns, the weave's interior
    and its two end stages) ``relative`` × the largest curvature of the waypoint curve over
    the run + ``allowance_per_m``.

    The tool should turn no sharper than the part's own path asks, with a margin: on the UR10
    blade weave (waypoint curve ≤ 6.2 1/m) the defaults allow ≤ 10.3 1/m.
    """

    relative: float = 1.5
    allowance_per_m: float = 1.0  # [1/m]

    def __post_init__(self) -> None:
        for name in ("relative", "allowance_per_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise PlanningError(f"CurvatureBound.{name} must be >= 0 and finite, got {value}")
        if self.relative == 0.0 and self.allowance_per_m == 0.0:
            raise PlanningError("CurvatureBound: relative and allowance_per_m are both 0 "
                                "(a straight path only)")

    def per_stage(self, curve: CubicSpline, constant_speed: np.ndarray) -> np.ndarray:
        """κ_max of each stage [1/m] for the waypoint ``curve`` (one piece per stage) and the
        stages' constant-speed flags (which make the runs)."""
        kappa = np.array([_max_curvature(curve, a, b)
                          for a, b in zip(curve.x[:-1], curve.x[1:], strict=True)])
        flags = np.asarray(constant_speed, dtype=bool)
        run = np.concatenate([[0], np.cumsum(flags[1:] != flags[:-1])])
        run_max = np.array([kappa[run == r].max() for r in range(run[-1] + 1)])
        return self.relative * run_max[run] + self.allowance_per_m


@dataclass(frozen=True)
class SplineGuess:
    """The clamped cubic joint spline through the waypoints (initial guess, Sec. 7)."""

    spline: CubicSpline  # t [s] -> q [rad], knots at the waypoints
    knot_times_s: np.ndarray  # (N+1,)


@dataclass(frozen=True)
class _Layout:
    """Where each block of variables sits in the NLP vector."""

    n_joints: int
    n_grid: int  # K grid points
    n_stages: int
    intervals: np.ndarray  # (N,) n_p
    stage_of_interval: np.ndarray  # (K-1,)
    waypoint_index: np.ndarray  # (N+1,)

    @property
    def n_z(self) -> int:  # per point: q, q̇, q̈
        return 3 * self.n_joints

    def offsets(self) -> dict[str, tuple[int, int]]:
        sizes = {"z_grid": self.n_z * self.n_grid, "z_mid": self.n_z * (self.n_grid - 1),
                 "dt": self.n_stages, "v_d": 1}
        out, start = {}, 0
        for name, size in sizes.items():
            out[name] = (start, start + size)
            start += size
        return out

    @property
    def n_variables(self) -> int:
        return self.offsets()["v_d"][1]


def nlp_variable_count(n_joints: int, n_stages: int, intervals_per_stage: int) -> int:
    """Variables of the NLP for ``n_stages`` stages of ``intervals_per_stage`` intervals each
    (``plan_time_optimal``'s layout: q, q̇, q̈ at grid points and midpoints, Δt_p, v_d)."""
    k_grid = n_stages * intervals_per_stage + 1
    return _Layout(n_joints, k_grid, n_stages, np.full(n_stages, intervals_per_stage),
                   np.empty(0, int), np.empty(0, int)).n_variables


def variable_indices(n_joints: int, intervals_per_stage: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Where ``plan_time_optimal``'s variables sit in its NLP vector for stages of
    ``intervals_per_stage`` (N,) intervals: [q; q̇; q̈] at the grid points (3 nq, K) and the
    midpoints (3 nq, K − 1), Δt_p (N,), v_d."""
    return _indices(_make_layout(n_joints, np.asarray(intervals_per_stage, dtype=int)))


@contextlib.contextmanager
def _single_threaded_blas():
    """MUMPS's BLAS (CasADi's bundled OpenBLAS) on one thread while planning, then as before.

    The fronts of this KKT system are small: a second BLAS thread doubles the CPU time of the
    solve and gains no wall time (measured: docs/planner.md, "Figures formerly in the
    code"); on a loaded machine it competes with the other jobs. Set
    before the NLP is built (set later, the woken thread pool keeps spinning). No-op where
    the library is not found.
    """
    library = Path(ca.__file__).parent / "libcasadi-tp-openblas.so"
    try:
        blas = ctypes.CDLL(str(library))
        get, set_ = blas.openblas_get_num_threads, blas.openblas_set_num_threads
    except (OSError, AttributeError):
        yield
        return
    previous = int(get())
    set_(1)
    try:
        yield
    finally:
        set_(previous)


@_single_threaded_blas()
def plan_time_optimal(
    robot: RobotModel,
    waypoints_q: np.ndarray,
    *,
    intervals_per_stage: int | Sequence[int] = 10,
    torque_fraction: float = DEFAULT_TORQUE_FRACTION,
    dt_bounds_s: tuple[float, float] = DT_BOUNDS_S,
    ramp_end_stages: bool = True,
    constant_speed_stages: Sequence[bool] | np.ndarray | None = None,
    path_tolerance_m: float | None = 1e-3,
    stage_length: bool = True,
    curvature_bound: CurvatureBound | None = None,
    exact_hessian: bool = True,
    tolerance: float = 1e-8,
    max_iterations: int = 1000,
    jit: bool | None = None,
    jit_cache: bool | str | Path = True,
    midpoint_torque: str = "on-violation",
    between_knots: bool = True,
    speed_band_edges: bool = True,
    speed_limit_mps: float | None = None,
    initial_trajectory: OptimalTrajectory | None = None,
    tool_curve: CubicSpline | None = None,
    ipopt_options: dict | None = None,
    verbose: bool = False,
    require_success: bool = True,
    retry_without_multipliers: bool = True,
    progress: Callable[[str], None] | None = None,
) -> OptimalTrajectory:
    """Minimum-time trajectory through ``waypoints_q`` (N+1, nq) [rad] at constant tool speed.

    Args:
        robot: the arm with its tool; limits from ``robot`` (acceleration limits included).
        waypoints_q: joint waypoints q_d^0 … q_d^N, N ≥ 1, inside the joint limits.
        intervals_per_stage: n_p, one int for all stages or one per stage.
        torque_fraction: usable share of the URDF effort limits (paper: 0.7).
        dt_bounds_s: bounds on every Δt_p [s].
        ramp_end_stages: first/last stage with speed ≤ v_d (default) instead of = v_d.
        constant_speed_stages: ``None`` (default): the speed = v_d on every interior stage (as
            ``ramp_end_stages`` says). Else one bool per stage: ‖J_v q̇‖ = v_d at every grid
            point of a ``True`` stage (its boundary nodes included, the two rest nodes and,
            with ``ramp_end_stages``, the first and last stage excepted), ≤ v_d on the others
            (a raster's passes at v_d, its turns free below it).
        path_tolerance_m: max TCP distance from the waypoint curve at grid points and
            midpoints [m]; ``None`` disables the constraint.
        stage_length: impose eq. 7 on the constant-speed stages (l_p the waypoint curve's
            arc length of the stage); ``False``: the stages' path lengths are free.
        curvature_bound: bound on the TCP path's curvature (lazy, see the module docstring),
            e.g. ``CurvatureBound()`` (the planned task's); ``None`` (default): unbounded
            (with ``stage_length`` the path still wiggles at up to ~40 1/m within the tube on
            the blade). The bound costs several solves' time (measured: docs/planner.md,
            "The smooth path", ``bench_smooth_path.py``).
        exact_hessian: exact Hessian of the Lagrangian, else IPOPT's limited-memory BFGS.
        tolerance: IPOPT ``tol`` (and ``constr_viol_tol``).
        max_iterations: IPOPT iteration limit.
        jit: compile the constraint derivatives with the C compiler (CasADi ``jit``); ``None``:
            when a compiler is found, and the cache is on or the grid has ≥ 200 points (the
            compiled code then outruns its compile time). Same results, faster (measured:
            docs/planner.md, "Adopted").
        jit_cache: keep the compiled code and reuse it for problems with the same robot and
            structure: ``True`` in ``nlp_blocks.default_cache_dir()``, a path: there,
            ``False``: compile every time.
        midpoint_torque: ``"on-violation"``: |u| is bounded at the grid points (eq. 10), and
            the problem is solved once more, from its solution, with midpoints bounded too if
            a midpoint torque exceeds its bound; ``"always"``: bounded at midpoints from the
            start (the same problem once solved; a third larger torque block in every
            iteration).
        between_knots: bound q̈ and the tool speed between the knots too (see the module
            docstring); ``False``: at grid points and midpoints only (the paper's eq. 10).
        speed_band_edges: with ``between_knots``, the first solve holds the speed band on the
            edges of the stages and runs (default: where the speed strays most, so that the
            dense check rarely asks for more: the UR10 weave in one solve); ``False``: on no
            interval, the check then adding the band rows where the speed strays. The
            program planner's pieces use ``False``: there the check asks for the rows on
            every interval anyway, and the first solve without them is the cheaper
            (measured: docs/planner.md, "Adopted", ``bench_planner.py --programs``).
        speed_limit_mps: an upper bound on v_d [m/s] (the common speed of a program planned in
            pieces, ``planners.trajectory.pieces``: minimum time puts v_d on the bound where the
            stages allow it); ``None``: unbounded.
        initial_trajectory: start IPOPT from this solution of the same waypoints and
            intervals instead of the spline guess, slowed down uniformly (q̇ × r, q̈ × r²,
            Δt_p / r) to ``speed_limit_mps`` where it is faster: a time-scaled solution
            satisfies every constraint again but the torque bound, which slowing down rarely
            breaks. Where it carries its solve's ``warm_start`` (a result of this function),
            IPOPT starts from its multipliers too, with the lazy rows of its last round
            (far fewer iterations on a raster piece planned again at the program's v_d;
            measured: docs/planner.md, "Adopted");
            should that solve fail, it is solved again from the trajectory alone, with a
            ``RuntimeWarning`` (unless ``retry_without_multipliers`` is ``False``). Another
            piece's solution moved onto these waypoints (``moved_start``) is such a start.
        retry_without_multipliers: see ``initial_trajectory``; ``False``: a failed solve from
            its multipliers is the result (a program's pieces plan such a piece again their
            own way, ``planners.trajectory.pieces``).
        tool_curve: the waypoint curve the tool path is held to (path tolerance, eq. 7's l_p,
            the curvature bound): a cubic spline with one piece per stage through the
            waypoints' TCP positions, e.g. the pieces of a longer program's curve; ``None``:
            ``trajectory.waypoint_curve`` of the waypoints.
        ipopt_options: extra IPOPT options, e.g. ``{"print_timing_statistics": "yes"}``;
            one IPOPT refuses is a ``PlanningError`` before any work (``check_ipopt_options``).
        verbose: print IPOPT's iteration log.
        require_success: raise ``PlanningError`` unless IPOPT converges.
        progress: receives a line (solve, iteration, T_f, elapsed) at IPOPT's first
            iteration and then at most every ``PROGRESS_INTERVAL_S``; ``None``: silent.

    Raises:
        PlanningError: bad input (naming the cause) or a failed solve (naming the IPOPT status
            and the most violated constraint group).
    """
    for name, flag in (("stage_length", stage_length), ("speed_band_edges", speed_band_edges),
                       ("retry_without_multipliers", retry_without_multipliers)):
        if not isinstance(flag, (bool, np.bool_)):
            raise PlanningError(f"{name} must be True or False, got {flag!r}")
    if curvature_bound is not None and not isinstance(curvature_bound, CurvatureBound):
        raise PlanningError(f"curvature_bound must be a CurvatureBound or None, got "
                            f"{curvature_bound!r}")
    if ipopt_options:
        check_ipopt_options(ipopt_options)
    t_start = time.perf_counter()
    waypoints = validate_waypoints(robot, waypoints_q)
    n_stages = waypoints.shape[0] - 1
    intervals = _intervals(intervals_per_stage, n_stages)
    _check_scalar("torque_fraction", torque_fraction, 0.0, 1.0)
    lo_dt, hi_dt = (float(x) for x in dt_bounds_s)
    if not (0.0 < lo_dt < hi_dt and np.isfinite(hi_dt)):
        raise PlanningError(f"dt_bounds_s must satisfy 0 < low < high, got {dt_bounds_s}")
    if path_tolerance_m is not None:
        _check_scalar("path_tolerance_m", path_tolerance_m, 0.0, np.inf)

    dyn = build_dynamics(robot.model, robot.tcp_frame_id)
    tau_max = torque_fraction * robot.effort_limits
    _check_rest_gravity(robot, waypoints, tau_max, torque_fraction)
    guess = spline_guess(robot, waypoints, tau_max)
    layout = _make_layout(robot.nq, intervals)
    constrained, ramp = _speed_masks(layout, ramp_end_stages)
    if constant_speed_stages is not None:
        constrained, ramp = _stage_speed_masks(layout, constant_speed_stages, ramp_end_stages)
    points_tcp = np.array([robot.tcp_pose(q).translation for q in waypoints])
    curve = waypoint_curve(points_tcp) if tool_curve is None else _check_tool_curve(
        tool_curve, points_tcp)
    if initial_trajectory is not None and not (
            isinstance(initial_trajectory, OptimalTrajectory)
            and np.array_equal(initial_trajectory.intervals_per_stage, intervals)
            and np.allclose(initial_trajectory.q_grid[initial_trajectory.waypoint_index],
                            waypoints, atol=1e-6)):
        raise PlanningError("initial_trajectory must be an OptimalTrajectory through the same "
                            "waypoints with the same intervals_per_stage")
    if speed_limit_mps is not None:
        _check_scalar("speed_limit_mps", speed_limit_mps, 0.0, np.inf)
        if not constrained.any():
            raise PlanningError("speed_limit_mps is given but no stage has the constant speed "
                                "(v_d is not defined)")
        guess = _slowed_guess(dyn, layout, guess, constrained, speed_limit_mps)
    cache_dir = (default_cache_dir() if jit_cache is True else None if jit_cache is False
                 else Path(jit_cache))
    # with the cache a robot's derivative code is compiled once (per block structure)
    use_jit = (compiler_available() and (cache_dir is not None or layout.n_grid >= _JIT_MIN_GRID)
               ) if jit is None else bool(jit)
    if midpoint_torque not in MIDPOINT_TORQUE_MODES:
        raise PlanningError(f"midpoint_torque must be one of {MIDPOINT_TORQUE_MODES}, "
                            f"got {midpoint_torque!r}")
    with_midpoint_torque = midpoint_torque == "always"
    options = _ipopt_options(exact_hessian, tolerance, max_iterations, verbose)
    options.update({f"ipopt.{k}": v for k, v in (ipopt_options or {}).items()})
    stage_kappa = (curvature_bound.per_stage(curve, _constant_speed_stages(layout, constrained))
                   if curvature_bound is not None
                   else np.full(n_stages, np.inf))
    interval_kappa = stage_kappa[layout.stage_of_interval]  # bound per interval [1/m]
    curved = np.zeros(layout.n_grid - 1, dtype=bool)  # intervals with curvature rows
    steady = constrained[:-1] & constrained[1:]  # intervals at constant speed
    banded = (steady & (_run_edges(steady) | _stage_edges(layout))
              if between_knots and speed_band_edges
              else np.zeros_like(steady))  # intervals with speed band rows
    carried = _carried_warm_start(initial_trajectory, layout)
    if carried is not None:  # the rows the previous solve ended with, from the start
        if between_knots:
            banded |= carried.speed_band_intervals & steady
        curved |= carried.curvature_intervals & np.isfinite(interval_kappa)
        with_midpoint_torque |= carried.midpoint_torque
    build_time, solve_time, iterations, solves, t_build = 0.0, 0.0, 0, 0, t_start
    # (x, SolverWarmStart, λ_x) of the previous solve; x None: the built start
    warm = None if carried is None else (None, carried, carried.bound_multipliers)
    while True:
        built = _build_nlp(dyn, robot, layout, waypoints, guess, curve, constrained, ramp,
                           tau_max, (lo_dt, hi_dt), path_tolerance_m, use_jit, cache_dir,
                           with_midpoint_torque, stage_length,
                           (curved, interval_kappa) if curved.any() else None, between_knots,
                           banded, speed_limit_mps, initial_trajectory)
        nlp = built.nlp
        solver_options = {**options, **(nlp.options if exact_hessian
                                        else {"jac_g": nlp.options["jac_g"]})}
        start = {"x0": built.x0}
        if warm is not None:  # from the previous solution (or initial_trajectory, slowed)
            solver_options.update(_WARM_START)  # and its multipliers
            start = {"x0": built.x0 if warm[0] is None else warm[0], "lam_x0": warm[2],
                     "lam_g0": _multipliers_by_group(nlp, warm[1], by_item=warm[0] is None)}
        reporter = None if progress is None else IpoptProgressCallback(
            layout.n_variables, int(nlp.lbg.size), solves + 1, t_start, progress)
        if reporter is not None:
            solver_options["iteration_callback"] = reporter
        solver = ca.nlpsol("time_optimal", "ipopt", nlp.problem, solver_options)
        build_time += time.perf_counter() - t_build

        t_solve = time.perf_counter()
        with interruptible() as interrupt:
            sol = solver(**start, lbx=built.lbx, ubx=built.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        solve_time += time.perf_counter() - t_solve
        st = solver.stats()
        status = str(st["return_status"])
        if interrupt.interrupted:  # CasADi turned Ctrl-C into NonIpopt_Exception_Thrown
            raise KeyboardInterrupt
        success = status in _SUCCESS
        iterations, solves = iterations + int(st["iter_count"]), solves + 1
        x, g = np.asarray(sol["x"]).ravel(), np.asarray(sol["g"]).ravel()
        if not success and warm is not None and warm[0] is None and retry_without_multipliers:
            warnings.warn(f"plan_time_optimal: the solve from initial_trajectory's multipliers "
                          f"ended with IPOPT status {status}; solving again from the "
                          f"trajectory alone", RuntimeWarning, stacklevel=2)
            warm, t_build = None, time.perf_counter()
            continue
        if not success and require_success:
            raise PlanningError(f"IPOPT failed with status {status}: "
                                f"{_worst_violation(built, x, g)}")
        stats = SolverStats(status, success, iterations, solve_time, build_time,
                            layout.n_variables, int(nlp.lbg.size), solves)
        trajectory = _unpack(dyn, layout, x, constrained, curve, stats)
        excess = np.abs(trajectory.tau_mid) / tau_max - 1.0
        v_dense, a_dense = _dense_tool_motion(dyn, trajectory)
        kappa = _dense_curvature(v_dense, a_dense, trajectory.speed_mps)  # (K-1,) [1/m]
        over = kappa > (1.0 + _CURVATURE_SLACK) * interval_kappa
        torque_over = not with_midpoint_torque and excess.max() > _MIDPOINT_TORQUE_SLACK
        off_speed = (steady & (_dense_speed_deviation(v_dense, trajectory.speed_mps)
                               > _SPEED_BAND_CHECK)
                     if between_knots else np.zeros_like(steady))
        lam_x = np.asarray(sol["lam_x"]).ravel()
        multipliers = SolverWarmStart(
            *_multipliers_of_groups(nlp, np.asarray(sol["lam_g"]).ravel()), lam_x,
            banded.copy(), curved.copy(), with_midpoint_torque)
        if not success or solves >= _MAX_SOLVES or not (
                torque_over or (over & ~curved).any() or (off_speed & ~banded).any()):
            # done, or only intervals with rows over their bound: the rows hold it at the
            # knots, between them the curvature may exceed it (as q̈ does)
            return replace(trajectory, max_path_curvature_per_m=float(kappa.max()),
                           warm_start=multipliers)
        # out of bounds: solve again from here with the midpoint torques bounded, curvature
        # rows on the intervals over their bound and speed band rows where it strays
        with_midpoint_torque = with_midpoint_torque or torque_over
        curved |= over
        if (off_speed & ~banded).any():  # all of them at once: one re-solve, not a chase
            banded |= steady
        warm = (x, multipliers, lam_x)
        t_build = time.perf_counter()


PROGRESS_INTERVAL_S = 1.0
"""Least time between two of ``plan_time_optimal``'s progress lines [s]."""


class IpoptProgressCallback(ca.Callback):
    """IPOPT's per-iteration callback (CasADi ``iteration_callback``): a progress line with
    the objective T_f [s] at the first iteration and then every ``PROGRESS_INTERVAL_S``."""

    def __init__(self, n_x: int, n_g: int, solve: int, t_start: float,
                 report: Callable[[str], None]) -> None:
        ca.Callback.__init__(self)
        self._n_x, self._n_g, self._solve, self._t_start = n_x, n_g, solve, t_start
        self._report, self._iteration, self._last = report, 0, -np.inf
        self.construct(f"progress_{solve}", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self._n_x)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self._n_g)
        return ca.Sparsity(0, 0)

    def eval(self, arg: list) -> list:
        self._iteration += 1
        now = time.perf_counter()
        if now - self._last >= PROGRESS_INTERVAL_S:
            self._last = now
            self._report(f"solve {self._solve}, IPOPT iteration {self._iteration}: T_f "
                         f"{float(arg[ca.nlpsol_out().index('f')]):.4f} s, "
                         f"{now - self._t_start:.1f} s")
        return [0]


def acceleration_between_knots(acceleration_limits: np.ndarray
                               ) -> tuple[ca.SX, ca.SX, np.ndarray]:
    """Eq. 12's q̈ inside an interval, the quadratic through q̈_k, q̈_{k+½}, q̈_{k+1}, at
    τ = f h for f in ``ACCELERATION_SAMPLES``: (the local variables [q̈_k, q̈_{k+½}, q̈_{k+1}]
    (3 nq,), the rows (4 nq,), their bound ±q̈_max [rad/s²] (4 nq, 1)); with the knots and the
    midpoint bounded too, |q̈| ≤ (1 + 1/24) q̈_max on the whole interval. Both planners' time
    stages use it."""
    n = len(acceleration_limits)
    loc = ca.SX.sym("l", 3 * n)
    a_k, a_m, a_k1 = loc[:n], loc[n:2 * n], loc[2 * n:]
    rows = []
    for f in ACCELERATION_SAMPLES:  # Lagrange weights of the three nodes at τ = f h
        w_k, w_m, w_k1 = 2 * (f - 0.5) * (f - 1), -4 * f * (f - 1), 2 * f * (f - 0.5)
        rows.append(w_k * a_k + w_m * a_m + w_k1 * a_k1)
    limit = np.tile(np.asarray(acceleration_limits, dtype=float),
                    len(ACCELERATION_SAMPLES))[:, None]
    return loc, ca.vertcat(*rows), limit


def _carried_warm_start(initial: OptimalTrajectory | None,
                        layout: _Layout) -> SolverWarmStart | None:
    """``initial``'s warm start where it has one for this layout (the same variables and
    intervals), else ``None``."""
    carried = None if initial is None else initial.warm_start
    if carried is None or carried.bound_multipliers.size != layout.n_variables \
            or carried.speed_band_intervals.shape != (layout.n_grid - 1,):
        return None
    return carried


def _slowed_guess(dyn: CasadiDynamics, layout: _Layout, guess: SplineGuess,
                  constrained: np.ndarray, speed_limit_mps: float) -> SplineGuess:
    """``guess`` slowed down uniformly to the mean tool speed ``speed_limit_mps`` on the
    constant-speed points where it is faster (slower in time, it keeps every limit)."""
    _, v_guess = _guess_points(dyn, layout, guess, constrained)
    if v_guess <= speed_limit_mps:
        return guess
    times = guess.knot_times_s * (v_guess / speed_limit_mps)
    return SplineGuess(CubicSpline(times, guess.spline(guess.knot_times_s), bc_type="clamped"),
                       times)


def _check_tool_curve(curve: CubicSpline, points_tcp: np.ndarray) -> CubicSpline:
    """``curve`` if it is a cubic spline with one piece per stage through ``points_tcp``."""
    if not isinstance(curve, CubicSpline) or curve.c.shape[:2] != (4, len(points_tcp) - 1):
        raise PlanningError(f"tool_curve must be a CubicSpline with {len(points_tcp) - 1} "
                            f"pieces (one per stage), got {curve!r}")
    miss = float(np.max(np.linalg.norm(curve(curve.x) - points_tcp, axis=1)))
    if miss > 1e-7:
        raise PlanningError(f"tool_curve misses the waypoints' TCP positions by up to "
                            f"{miss:.2e} m")
    return curve


def validate_waypoints(robot: RobotModel, waypoints_q: np.ndarray) -> np.ndarray:
    """Waypoints as a float array (N+1, nq); ``PlanningError`` naming the bad index and joint."""
    try:
        waypoints = np.asarray(waypoints_q, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PlanningError(f"waypoints are not numeric: {exc}") from exc
    if waypoints.ndim != 2 or waypoints.shape[1] != robot.nq or waypoints.shape[0] < 2:
        raise PlanningError(
            f"waypoints must have shape (N+1 >= 2, {robot.nq}), got {waypoints.shape}")
    bad = np.argwhere(~np.isfinite(waypoints))
    if bad.size:
        i, j = bad[0]
        raise PlanningError(f"waypoint {i} joint {ARM_JOINT_NAMES[j]} is not finite (NaN/inf)")
    for name, test, bound in (("below the lower", waypoints < robot.position_lower,
                               robot.position_lower),
                              ("above the upper", waypoints > robot.position_upper,
                               robot.position_upper)):
        bad = np.argwhere(test)
        if bad.size:
            i, j = bad[0]
            raise PlanningError(
                f"waypoint {i} joint {ARM_JOINT_NAMES[j]} = {waypoints[i, j]:.4f} rad is {name} "
                f"joint limit {bound[j]:.4f} rad")
    steps = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    if np.any(steps < 1e-9):
        i = int(np.flatnonzero(steps < 1e-9)[0])
        raise PlanningError(f"waypoints {i} and {i + 1} are repeated (identical joint positions)")
    data = robot.new_data()
    points = np.array([robot.tcp_pose(q, data).translation for q in waypoints])
    chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if np.any(chords < 1e-6):
        i = int(np.flatnonzero(chords < 1e-6)[0])
        raise PlanningError(f"waypoints {i} and {i + 1} put the TCP at the same position "
                            f"({chords[i]:.2e} m apart): no tool path between them")
    return waypoints


def _check_rest_gravity(robot: RobotModel, waypoints: np.ndarray, tau_max: np.ndarray,
                        torque_fraction: float) -> None:
    """At the rest ends u = g(q) (eq. 4 as resolved): ``PlanningError`` if it is over a bound."""
    data = robot.new_data()
    for i in (0, len(waypoints) - 1):
        gravity = pin.computeGeneralizedGravity(robot.model, data, waypoints[i])
        over = np.flatnonzero(np.abs(gravity) > tau_max)
        if over.size:
            j = int(over[0])
            raise PlanningError(
                f"infeasible: at rest at waypoint {i} joint {ARM_JOINT_NAMES[j]} holds "
                f"{abs(gravity[j]):.2f} N m of gravity torque, above torque_fraction "
                f"{torque_fraction} x effort = {tau_max[j]:.2f} N m")


def spline_guess(robot: RobotModel, waypoints: np.ndarray, tau_max: np.ndarray,
                 samples_per_stage: int = 20) -> SplineGuess:
    """Clamped cubic spline through ``waypoints`` with knot intervals ∝ TCP chord length (×2 on
    the two end stages when there are more than two), its
    time scaled uniformly (bisection on the scale) so that q̇, q̈ and |τ| ≤ ``tau_max`` hold at
    ``samples_per_stage`` samples per stage (where the rest torque allows it)."""
    data = robot.new_data()
    points = np.array([robot.tcp_pose(q, data).translation for q in waypoints])
    durations = np.linalg.norm(np.diff(points, axis=0), axis=1)  # ∝ chord: constant speed
    if durations.size > 2:  # end stages: a constant-acceleration ramp takes twice as long
        durations[[0, -1]] *= 2.0
    knots = np.concatenate([[0.0], np.cumsum(durations / durations.sum())])
    base = CubicSpline(knots, waypoints, bc_type="clamped")
    s = np.concatenate([np.linspace(a, b, samples_per_stage, endpoint=False)
                        for a, b in zip(knots[:-1], knots[1:], strict=True)] + [knots[-1:]])
    q, dq, ddq = base(s), base(s, 1), base(s, 2)

    def feasible(duration: float) -> bool:
        qd, qdd = dq / duration, ddq / duration**2
        if np.any(np.abs(qd) > robot.velocity_limits) or np.any(
                np.abs(qdd) > robot.acceleration_limits):
            return False
        tau = np.array([pin.rnea(robot.model, data, *x) for x in zip(q, qd, qdd, strict=True)])
        gravity = np.array([pin.computeGeneralizedGravity(robot.model, data, qi) for qi in q])
        return bool(np.all((np.abs(tau) <= tau_max) | (np.abs(tau) <= np.abs(gravity))))

    lo = 0.0
    hi = max(1e-3, float(np.max(np.abs(dq) / robot.velocity_limits)),
             float(np.sqrt(np.max(np.abs(ddq) / robot.acceleration_limits))))
    for _ in range(40):
        if feasible(hi):
            break
        lo, hi = hi, 2.0 * hi
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    duration = 1.02 * hi
    times = knots * duration
    return SplineGuess(CubicSpline(times, waypoints, bc_type="clamped"), times)


@dataclass(frozen=True)
class _Nlp:
    nlp: BlockNlp
    x0: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray


def _build_nlp(dyn: CasadiDynamics, robot: RobotModel, layout: _Layout, waypoints: np.ndarray,
               guess: SplineGuess, curve: CubicSpline, constrained: np.ndarray, ramp: np.ndarray,
               tau_max: np.ndarray, dt_bounds: tuple[float, float],
               path_tolerance_m: float | None, jit: bool, cache_dir: Path | None,
               midpoint_torque: bool, stage_length: bool = False,
               curvature: tuple[np.ndarray, np.ndarray] | None = None,
               between_knots: bool = False, speed_band: np.ndarray | None = None,
               speed_limit: float | None = None,
               start: OptimalTrajectory | None = None) -> _Nlp:
    n, nz, k_grid = layout.n_joints, layout.n_z, layout.n_grid
    n_points = 2 * k_grid - 1
    idx_grid, idx_mid, idx_dt, idx_v = _indices(layout)
    idx_points = np.hstack([idx_grid, idx_mid])  # (nz, 2K-1): grid points, then midpoints
    no_par = np.zeros((0, 1))
    z, par0 = ca.SX.sym("z", nz), ca.SX.sym("par", 0)
    blocks = []

    # eq. 3 Simpson defect + Hermite midpoint on each interval; F = [q̇; q̈] of X = [q; q̇].
    loc = ca.SX.sym("l", 3 * nz + 1)
    zk, zm, zk1, h = loc[:nz], loc[nz:2 * nz], loc[2 * nz:3 * nz], _DT_REF_S * loc[3 * nz]
    xk, xm, xk1 = zk[:2 * n], zm[:2 * n], zk1[:2 * n]
    fk, fm, fk1 = zk[n:], zm[n:], zk1[n:]
    simpson = xk1 - xk - h / 6.0 * (fk + 4.0 * fm + fk1)  # eq. 3
    hermite = xm - 0.5 * (xk + xk1) - h / 8.0 * (fk - fk1)
    var = np.vstack([idx_grid[:, :-1], idx_mid, idx_grid[:, 1:],
                     idx_dt[layout.stage_of_interval][None, :]])
    blocks.append(_block("collocation defect (Simpson eq. 3 / Hermite midpoint)", "collocation",
                         [loc, par0], ca.vertcat(simpson, hermite), var, no_par, 0.0, 0.0))

    # eq. 1 and 10: |u| = |RNEA(q, q̇, q̈)| ≤ torque_fraction · effort, at grid points (and
    # midpoints when asked).
    effort = robot.effort_limits
    tau = dyn.rnea(z[:n], z[n:2 * n], z[2 * n:]) / effort
    blocks.append(_block("torque bound (eq. 10, u / effort)", "torque", [z, par0], tau,
                         idx_points if midpoint_torque else idx_grid, no_par,
                         -tau_max[:, None] / effort[:, None], tau_max[:, None] / effort[:, None]))

    # eqs. 5, 9: ‖J_v q̇‖² − v_d² = 0 (interior) or ≤ 0 (end stages), scaled by the guess speed.
    x0_z, v_guess = _guess_points(dyn, layout, guess, constrained | ramp)
    # (Problem data enter the blocks as parameters, not constants: their compiled code depends
    # on the robot only and is cached across waypoint sets, see ``nlp_blocks``.)
    loc, par = ca.SX.sym("l", 2 * n + 1), ca.SX.sym("par", 1)  # par: 1 / v_guess²
    p_tcp, _, v_tcp = dyn.tcp(loc[:n], loc[n:2 * n])
    speed = (ca.sumsqr(v_tcp) - loc[2 * n] ** 2) * par[0]
    for name, fid, mask, low in (
            ("tool speed = v_d (eq. 5)", "speed", constrained, 0.0),
            ("tool speed <= v_d (end stages)", "ramp_speed", ramp, -np.inf)):
        if mask.any():
            var = np.vstack([idx_grid[:2 * n, mask], np.full((1, int(mask.sum())), idx_v)])
            blocks.append(_block(name, fid, [loc, par], speed, var,
                                 np.full((1, 1), 1.0 / v_guess**2), low, 0.0))

    # Speed between knots, on the intervals in ``speed_band``: at τ = h/6 … 5h/6 of eq. 12
    # (q from q̇, q̇ from q̈) (1 − δ) v_d ≤ ‖J_v q̇‖ ≤ (1 + δ) v_d, δ = _SPEED_BAND, squared
    # and scaled as the rows above.
    if speed_band is not None and speed_band.any():
        loc = ca.SX.sym("l", 3 * nz + 2)  # z_k, z_{k+½}, z_{k+1}, Δt_p, v_d
        zk, zm, zk1 = loc[:nz], loc[nz:2 * nz], loc[2 * nz:3 * nz]
        h, v_d = _DT_REF_S * loc[3 * nz], loc[3 * nz + 1]
        rows = []
        for f in _SPEED_BAND_SAMPLES:
            x_f = hermite_simpson_cubic(zk[:2 * n], zk[n:], zm[n:], zk1[n:], h, f * h)[0]
            q_f, qd_f = ca.vertsplit(x_f, [0, n, 2 * n])  # eq. 12: X = [q; q̇] at τ = f h
            speed_sq = ca.sumsqr(dyn.tcp(q_f, qd_f)[2])
            rows += [(speed_sq - (1.0 + _SPEED_BAND) ** 2 * v_d**2) * par[0],
                     (speed_sq - (1.0 - _SPEED_BAND) ** 2 * v_d**2) * par[0]]
        var = np.vstack([idx_grid[:, :-1][:, speed_band], idx_mid[:, speed_band],
                         idx_grid[:, 1:][:, speed_band],
                         idx_dt[layout.stage_of_interval][None, speed_band],
                         np.full((1, int(speed_band.sum())), idx_v)])
        below = np.tile([[-np.inf], [0.0]], (len(_SPEED_BAND_SAMPLES), 1))
        above = np.tile([[0.0], [np.inf]], (len(_SPEED_BAND_SAMPLES), 1))
        blocks.append(_block("tool speed between knots (eq. 12 at h/6 ... 5h/6)",
                             "speed_between_knots", [loc, par], ca.vertcat(*rows), var,
                             np.full((1, 1), 1.0 / v_guess**2), below, above))

    # Path tolerance: ‖p_tcp(q) − c_p(σ̂(q))‖² ≤ tol², σ̂ one Gauss-Newton foot-point step from
    # the guess's foot point σ_0, kept inside the path ends (conservative: any curve point is at
    # least as far as the foot point).
    if path_tolerance_m is not None:
        q = ca.SX.sym("q", n)
        par = ca.SX.sym("par", 16)  # σ_0, c(σ) coefficients (3, 4), σ range (2), 1 / tol²
        sig0, coef, sig_range = par[0], ca.reshape(par[1:13], 3, 4), par[13:15]
        p_q = dyn.tcp(q, ca.SX.zeros(n))[0]

        def curve_at(sig):
            return coef[:, 0] + sig * (coef[:, 1] + sig * (coef[:, 2] + sig * coef[:, 3]))

        dc0 = coef[:, 1] + sig0 * (2.0 * coef[:, 2] + 3.0 * sig0 * coef[:, 3])
        sig = sig0 + ca.dot(p_q - curve_at(sig0), dc0) / ca.sumsqr(dc0)
        sig = ca.fmin(ca.fmax(sig, sig_range[0]), sig_range[1])
        deviation = ca.sumsqr(p_q - curve_at(sig)) * par[15]
        stage_of_point = np.concatenate([_stage_of_grid(layout), layout.stage_of_interval])
        points = np.asarray(dyn.tcp.map(n_points)(x0_z[:n], x0_z[n:2 * n])[0]).T
        ranges = np.array([[SIGMA_RANGE[0]], [SIGMA_RANGE[1]]]).repeat(n_points, axis=1)
        ranges[0, stage_of_point == 0] = 0.0
        ranges[1, stage_of_point == layout.n_stages - 1] = 1.0
        params = np.vstack([_foot_parameters(curve, points, stage_of_point)[None, :],
                            _piece_coefficients(curve)[:, stage_of_point], ranges,
                            np.full((1, n_points), 1.0 / path_tolerance_m**2)])
        blocks.append(_block("path tolerance (TCP within tol of the waypoint curve)", "path",
                             [q, par], deviation, idx_points[:n], params, -np.inf, 1.0))

    # eq. 7: l_p = v_d n_p Δt_p on the constant-speed stages, l_p the waypoint curve's arc
    # length of the stage (relative: (v_d n_p Δt_p − l_p) / l_p = 0).
    speed_stages = _constant_speed_stages(layout, constrained)
    if stage_length and speed_stages.any():
        stages = np.flatnonzero(speed_stages)
        loc, par = ca.SX.sym("l", 2), ca.SX.sym("par", 2)  # (Δt_p, v_d), (l_p, n_p)
        length = (par[1] * _DT_REF_S * loc[0] * loc[1] - par[0]) / par[0]
        var = np.vstack([idx_dt[stages], np.full(stages.size, idx_v)])
        params = np.vstack([piece_arc_lengths(curve)[stages], layout.intervals[stages]])
        blocks.append(_block("stage length (eq. 7, l_p = v_d n_p Δt_p)", "stage_length",
                             [loc, par], length, var, params, 0.0, 0.0))

    # Path curvature: ‖v × a‖² ≤ κ_max² ‖v‖⁶ (κ = ‖v × a‖ / ‖v‖³) at the grid points and
    # midpoints of the intervals in ``curvature``, scaled by 1 / (κ_max² v_guess⁶).
    if curvature is not None:
        intervals, interval_kappa = curvature
        on_grid = np.zeros(k_grid, dtype=bool)
        on_grid[:-1] |= intervals
        on_grid[1:] |= intervals
        on_grid[[0, k_grid - 1]] = False  # rest: v = 0
        bound_grid = np.full(k_grid, np.inf)
        bound_grid[:-1] = interval_kappa
        bound_grid[1:] = np.minimum(bound_grid[1:], interval_kappa)
        points = np.concatenate([on_grid, intervals])
        bound = np.concatenate([bound_grid, interval_kappa])[points]
        v_tcp = dyn.tcp(z[:n], z[n:2 * n])[2]
        a_tcp = dyn.tcp_acceleration(z[:n], z[n:2 * n], z[2 * n:])
        par = ca.SX.sym("par", 2)  # κ_max², 1 / (κ_max² v_guess⁶)
        excess = (ca.sumsqr(ca.cross(v_tcp, a_tcp)) - par[0] * ca.sumsqr(v_tcp) ** 3) * par[1]
        params = np.vstack([bound**2, 1.0 / (bound**2 * v_guess**6)])
        blocks.append(_block("path curvature (|v x a| <= kappa_max |v|^3)", "curvature",
                             [z, par], excess, idx_points[:, points], params, -np.inf, 0.0))

    # q̈ between knots: the quadratic through q̈_k, q̈_{k+½}, q̈_{k+1} (eq. 12) at τ = h/6,
    # h/3, 2h/3, 5h/6 within ±q̈_max. With the knots and the midpoint bounded too (samples
    # h/6 apart), |q̈| ≤ (1 + 1/24) q̈_max on the whole interval: a quadratic within ±1 at
    # samples d apart exceeds 1 by at most c d²/4, c ≤ 2 / (D² − d²/4) its curvature, D ≥ 7/12
    # the distance from its vertex to the far end of the interval.
    if between_knots:
        loc, rows, limit = acceleration_between_knots(robot.acceleration_limits)
        var = np.vstack([idx_grid[2 * n:, :-1], idx_mid[2 * n:], idx_grid[2 * n:, 1:]])
        blocks.append(_block("acceleration bound between knots (eq. 12 at h/6 ... 5h/6)",
                             "acceleration_between_knots", [loc, par0], rows,
                             var, no_par, -limit, limit))

    # Variable bounds: limits, waypoints (eq. 8), rest at both ends (eq. 4), Δt_p.
    lower = np.concatenate([robot.position_lower, -robot.velocity_limits,
                            -robot.acceleration_limits])
    upper = np.concatenate([robot.position_upper, robot.velocity_limits,
                            robot.acceleration_limits])
    lbx, ubx = np.empty(layout.n_variables), np.empty(layout.n_variables)
    lbx[idx_points], ubx[idx_points] = lower[:, None], upper[:, None]
    lbx[idx_grid[:n, layout.waypoint_index]] = waypoints.T
    ubx[idx_grid[:n, layout.waypoint_index]] = waypoints.T
    lbx[idx_grid[n:, [0, -1]]] = ubx[idx_grid[n:, [0, -1]]] = 0.0
    lbx[idx_dt], ubx[idx_dt] = dt_bounds[0] / _DT_REF_S, dt_bounds[1] / _DT_REF_S
    lbx[idx_v], ubx[idx_v] = 0.0, np.inf
    if not constrained.any():
        lbx[idx_v] = ubx[idx_v] = v_guess  # no speed constraint: v_d is not a decision
    x0 = np.empty(layout.n_variables)
    x0[idx_points] = x0_z
    x0[idx_dt] = np.diff(guess.knot_times_s) / layout.intervals / _DT_REF_S
    x0[idx_v] = v_guess
    if speed_limit is not None:
        ubx[idx_v] = x0[idx_v] = speed_limit
    if start is not None:  # a solution of the same stages, slowed down to the speed limit
        rate = 1.0 if speed_limit is None else min(1.0, speed_limit / start.speed_mps)
        for idx, (q, qd, qdd) in ((idx_grid, (start.q_grid, start.qd_grid, start.qdd_grid)),
                                  (idx_mid, (start.q_mid, start.qd_mid, start.qdd_mid))):
            x0[idx] = np.hstack([q, rate * qd, rate**2 * qdd]).T
        x0[idx_dt] = start.stage_dt_s / rate / _DT_REF_S
        x0[idx_v] = rate * start.speed_mps
    weights = np.zeros(layout.n_variables)
    weights[idx_dt] = _DT_REF_S * layout.intervals  # eq. 11: T_f = Σ_p n_p Δt_p
    nlp = assemble_nlp(layout.n_variables, weights, blocks, jit, cache_dir)
    return _Nlp(nlp, np.clip(x0, lbx, ubx), lbx, ubx)


_WARM_START = {  # IPOPT from a previous solution and its multipliers: keep them, do not push
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": 1e-6,
    "ipopt.warm_start_slack_bound_push": 1e-6,
    "ipopt.warm_start_mult_bound_push": 1e-6,
}


def _multipliers_of_groups(nlp: BlockNlp, lam_g: np.ndarray
                           ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """λ_g of each group and its items' anchors, by group name."""
    return ({group.name: lam_g[group.start:group.stop] for group in nlp.groups},
            {group.name: group.anchors for group in nlp.groups})


def _multipliers_by_group(nlp: BlockNlp, previous: SolverWarmStart, by_item: bool) -> np.ndarray:
    """λ_g for ``nlp`` from a previous solve's multipliers. A group with the same items keeps
    its values. Otherwise, ``by_item`` (a start from ``initial_trajectory``, which may be
    another piece's solution moved onto these waypoints, ``moved_start``): each item (the
    rows of one grid point, interval or stage) gets those of the previous item with its
    anchor, a new one 0; else (this problem solved again with rows added: the curvature rows,
    the midpoint torques) the group starts at 0, as the rows it grew by do."""
    lam = np.zeros(nlp.lbg.size)
    for group in nlp.groups:
        old = previous.constraint_multipliers.get(group.name)
        old_anchors = previous.constraint_anchors.get(group.name)
        if old is None or old_anchors is None:
            continue
        if np.array_equal(old_anchors, group.anchors):
            lam[group.start:group.stop] = old
        elif by_item:
            found, at = match_anchors(old_anchors, group.anchors)
            rows = lam[group.start:group.stop].reshape(group.anchors.size, group.rows_per_item)
            rows[found] = old.reshape(old_anchors.size, group.rows_per_item)[at]
    return lam


def _constant_speed_stages(layout: _Layout, constrained: np.ndarray) -> np.ndarray:
    """Stages whose interior grid points all have ‖J_v q̇‖ = v_d (eq. 9) imposed."""
    return np.array([constrained[layout.waypoint_index[p] + 1:layout.waypoint_index[p + 1]].all()
                     and constrained[layout.waypoint_index[p]] and
                     constrained[layout.waypoint_index[p + 1]] for p in range(layout.n_stages)])


def _run_edges(steady: np.ndarray, width: int = 3) -> np.ndarray:
    """The first and last ``width`` intervals of each run of constant-speed intervals: where
    the speed between knots strays most (the ramp's or turn's acceleration carries over)."""
    edges = np.zeros_like(steady)
    padded = np.concatenate([[False], steady, [False]])
    starts = np.flatnonzero(padded[1:-1] & ~padded[:-2])
    stops = np.flatnonzero(padded[1:-1] & ~padded[2:]) + 1
    for a, b in zip(starts, stops, strict=True):
        edges[a:min(a + width, b)] = True
        edges[max(b - width, a):b] = True
    return edges


def _stage_edges(layout: _Layout) -> np.ndarray:
    """The first and last interval of each stage (next to a waypoint, where Δt_p changes)."""
    first = layout.waypoint_index[:-1]
    edges = np.zeros(layout.n_grid - 1, dtype=bool)
    edges[first] = edges[first + layout.intervals - 1] = True
    return edges


def _dense_tool_motion(dyn: CasadiDynamics,
                       trajectory: OptimalTrajectory) -> tuple[np.ndarray, np.ndarray]:
    """TCP velocity and acceleration [m/s, m/s²] (K-1) m × 3 on ``_CURVATURE_SAMPLES`` = m
    samples of eq. 12 in each interval (interval k: rows k m … k m + m - 1)."""
    t = trajectory.dense_times(_CURVATURE_SAMPLES)[:-1]
    sample = trajectory.sample(t)
    v = np.asarray(dyn.tcp.map(t.size)(sample.q.T, sample.qd.T)[2]).T
    a = np.asarray(dyn.tcp_acceleration.map(t.size)(sample.q.T, sample.qd.T, sample.qdd.T)).T
    return v, a


def _dense_speed_deviation(v: np.ndarray, speed_mps: float) -> np.ndarray:
    """Largest |‖v‖ / v_d − 1| in each interval (K-1,) of ``_dense_tool_motion``'s ``v``."""
    deviation = np.abs(np.linalg.norm(v, axis=1) / speed_mps - 1.0)
    return deviation.reshape(-1, _CURVATURE_SAMPLES).max(axis=1)


def _max_curvature(curve: CubicSpline, a: float, b: float, samples: int = 64) -> float:
    """Largest curvature ‖c' × c''‖ / ‖c'‖³ [1/m] of ``curve`` on [a, b]."""
    phi = np.linspace(a, b, samples)
    d1, d2 = curve(phi, 1), curve(phi, 2)
    return float(np.max(np.linalg.norm(np.cross(d1, d2), axis=1)
                        / np.linalg.norm(d1, axis=1) ** 3))


def _dense_curvature(v: np.ndarray, a: np.ndarray, speed_mps: float) -> np.ndarray:
    """Largest TCP path curvature ‖v × a‖ / ‖v‖³ [1/m] in each interval (K-1,) of
    ``_dense_tool_motion``'s samples, skipping samples slower than ``_CURVATURE_MIN_SPEED`` ×
    v_d (next to the rest ends the path direction is not defined); 0 where all are skipped."""
    speed = np.linalg.norm(v, axis=1)
    fast = speed >= _CURVATURE_MIN_SPEED * speed_mps
    kappa = np.where(fast, np.linalg.norm(np.cross(v, a), axis=1)
                     / np.where(fast, speed, 1.0) ** 3, 0.0)
    return kappa.reshape(-1, _CURVATURE_SAMPLES).max(axis=1)


def _block(name: str, fid: str, inputs: list, expr: ca.SX, var_index: np.ndarray,
           params: np.ndarray, lower, upper) -> ConstraintBlock:
    """A ``ConstraintBlock`` of ``expr`` over the columns of ``var_index``; bounds broadcast."""
    items = var_index.shape[1]
    m = expr.numel()
    params = np.broadcast_to(params, (params.shape[0], items)) if params.shape[1] == 1 \
        else params
    return ConstraintBlock(name, ca.Function(fid, inputs, [expr]),
                           np.asarray(var_index, dtype=int), np.asarray(params, dtype=float),
                           np.broadcast_to(np.asarray(lower, dtype=float), (m, items)),
                           np.broadcast_to(np.asarray(upper, dtype=float), (m, items)))


def _indices(layout: _Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Variable indices: z at grid points (nz, K), at midpoints (nz, K-1), Δt_p (N,), v_d."""
    off = layout.offsets()
    nz, k = layout.n_z, layout.n_grid
    idx_grid = np.arange(*off["z_grid"]).reshape(k, nz).T
    idx_mid = np.arange(*off["z_mid"]).reshape(k - 1, nz).T
    return idx_grid, idx_mid, np.arange(*off["dt"]), off["v_d"][0]


def _guess_points(dyn: CasadiDynamics, layout: _Layout, guess: SplineGuess,
                  speed_points: np.ndarray) -> tuple[np.ndarray, float]:
    """Spline values [q; q̇; q̈] at grid points then midpoints (nz, 2K-1), and the mean TCP
    speed [m/s] of the guess over ``speed_points`` (grid mask)."""
    t_grid = _grid_times(layout, guess)
    t_mid = 0.5 * (t_grid[1:] + t_grid[:-1])
    t_all = np.concatenate([t_grid, t_mid])
    z = np.vstack([guess.spline(t_all, d).T for d in range(3)])
    n = layout.n_joints
    z[n:, [0, layout.n_grid - 1]] = 0.0  # rest at both ends (eq. 4)
    speed = np.linalg.norm(np.asarray(dyn.tcp.map(layout.n_grid)(
        z[:n, :layout.n_grid], z[n:2 * n, :layout.n_grid])[2]), axis=0)
    pts = speed_points if speed_points.any() else np.ones(layout.n_grid, dtype=bool)
    return z, float(max(np.mean(speed[pts]), 1e-3))


def _grid_times(layout: _Layout, guess: SplineGuess) -> np.ndarray:
    parts = [np.linspace(a, b, m, endpoint=False) for a, b, m in
             zip(guess.knot_times_s[:-1], guess.knot_times_s[1:], layout.intervals, strict=True)]
    return np.concatenate(parts + [guess.knot_times_s[-1:]])


def _stage_of_grid(layout: _Layout) -> np.ndarray:
    """Stage of each grid point (a shared node counts for the stage it starts; the last node
    for the last stage)."""
    return np.concatenate([layout.stage_of_interval, [layout.n_stages - 1]])


def _piece_coefficients(curve: CubicSpline) -> np.ndarray:
    """Per stage, the curve piece as a cubic in the normalised parameter σ ∈ [0, 1]: (12, N),
    column-major (3, 4) with columns the powers σ^0 … σ^3."""
    length = np.diff(curve.x)
    c = curve.c  # (4, N, 3): highest power first, in the local parameter φ − φ_p
    powers = np.stack([c[3], c[2] * length[:, None], c[1] * length[:, None] ** 2,
                       c[0] * length[:, None] ** 3], axis=2)  # (N, 3, 4)
    return powers.transpose(0, 2, 1).reshape(len(length), 12).T


def _foot_parameters(curve: CubicSpline, points: np.ndarray, stage: np.ndarray) -> np.ndarray:
    """Normalised foot-point parameter σ of each point on its stage's piece (dense search)."""
    sigma = np.linspace(SIGMA_RANGE[0], SIGMA_RANGE[1], 301)
    knots, length = curve.x[:-1], np.diff(curve.x)
    out = np.empty(len(points))
    for chunk in np.array_split(np.arange(len(points)), max(1, len(points) // 256)):
        s = stage[chunk]  # a few hundred points at a time (the same values as one by one)
        phi = knots[s][:, None] + sigma[None, :] * length[s][:, None]
        c = curve(phi.ravel(), extrapolate=True).reshape(chunk.size, sigma.size, -1)
        out[chunk] = sigma[np.argmin(np.sum((c - points[chunk, None, :]) ** 2, axis=2), axis=1)]
    return out


def _make_layout(n_joints: int, intervals: np.ndarray) -> _Layout:
    stage_of_interval = np.repeat(np.arange(intervals.size), intervals)
    waypoint_index = np.concatenate([[0], np.cumsum(intervals)])
    return _Layout(n_joints, int(intervals.sum()) + 1, int(intervals.size), intervals,
                   stage_of_interval, waypoint_index)


def _speed_masks(layout: _Layout, ramp_end_stages: bool) -> tuple[np.ndarray, np.ndarray]:
    """Grid masks: speed = v_d (``constrained``) and speed ≤ v_d (``ramp``)."""
    k = layout.n_grid
    constrained = np.zeros(k, dtype=bool)
    ramp = np.zeros(k, dtype=bool)
    if not ramp_end_stages:
        constrained[1:k - 1] = True  # strict: all but the two rest nodes
    else:
        if layout.n_stages >= 3:  # interior stages, their boundary nodes included
            constrained[layout.waypoint_index[1]:layout.waypoint_index[-2] + 1] = True
        ramp[1:k - 1] = ~constrained[1:k - 1]
    if not constrained.any():  # no constant-speed stage: v_d is not defined by the NLP
        ramp[:] = False
    return constrained, ramp


def _stage_speed_masks(layout: _Layout, stages: Sequence[bool] | np.ndarray,
                       ramp_end_stages: bool) -> tuple[np.ndarray, np.ndarray]:
    """Grid masks from a per-stage flag (``plan_time_optimal``'s ``constant_speed_stages``):
    speed = v_d on the grid points of flagged stages, ≤ v_d on every other point but the two
    rest nodes."""
    flags = np.asarray(stages)
    if flags.shape != (layout.n_stages,) or flags.dtype != bool:
        raise PlanningError(f"constant_speed_stages must be {layout.n_stages} bools (one per "
                            f"stage), got {np.shape(flags)} of {flags.dtype}")
    flags = flags.copy()
    if ramp_end_stages:
        flags[[0, -1]] = False
    k = layout.n_grid
    constrained = np.zeros(k, dtype=bool)
    for p in np.flatnonzero(flags):
        constrained[layout.waypoint_index[p]:layout.waypoint_index[p + 1] + 1] = True
    constrained[[0, k - 1]] = False  # rest
    ramp = np.zeros(k, dtype=bool)
    ramp[1:k - 1] = ~constrained[1:k - 1]
    if not constrained.any():
        ramp[:] = False
    return constrained, ramp


def _intervals(intervals_per_stage: int | Sequence[int], n_stages: int) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(intervals_per_stage))
    if arr.size == 1:
        arr = np.full(n_stages, arr.item())
    if arr.shape != (n_stages,) or not np.all(np.equal(np.mod(arr, 1), 0)) or np.any(arr < 1):
        raise PlanningError(f"intervals_per_stage must be a positive int or {n_stages} positive "
                            f"ints (one per stage), got {intervals_per_stage!r}")
    return arr.astype(int)


def _check_scalar(name: str, value: float, low: float, high: float) -> None:
    if not (np.isfinite(value) and low < value <= high):
        raise PlanningError(f"{name} must be in ({low}, {high}], got {value}")


def _ipopt_options(exact_hessian: bool, tolerance: float, max_iterations: int,
                   verbose: bool) -> dict:
    return {
        "ipopt.linear_solver": "mumps",
        # AMF fill-reducing ordering. MUMPS's automatic choice (7) is AMF on small KKT systems
        # (bit-identical plans up to the UR10's 44 waypoints) and switches to another ordering
        # on larger ones, where it costs more per factorization and takes more iterations;
        # AMD (0), METIS (5), QAMD (6), PORD (4) were slower (measured: docs/planner.md,
        # "Figures formerly in the code"). Pass ipopt_options={"mumps_pivot_order": 7} for
        # the automatic choice.
        "ipopt.mumps_pivot_order": 2,
        # MUMPS's working space 50 % over its estimate (IPOPT's default: 1000 %, which it
        # allocates and faults in at every factorization): faster, the same iterations
        # (measured: docs/planner.md, "Adopted"); where the space runs short IPOPT enlarges it
        # and factorizes again
        "ipopt.mumps_mem_percent": 50,
        "ipopt.hessian_approximation": "exact" if exact_hessian else "limited-memory",
        "ipopt.tol": tolerance,
        "ipopt.constr_viol_tol": tolerance,
        "ipopt.max_iter": max_iterations,
        # adaptive: fewer iterations than monotone on both blade tasks (measured:
        # docs/planner.md, "Figures formerly in the code"; bench_planner.py --ipopt-option
        # mu_strategy=monotone prints the current counts)
        "ipopt.mu_strategy": "adaptive",
        "ipopt.print_level": 5 if verbose else 0,
        "ipopt.sb": "yes",
        "print_time": verbose,
    }


def check_ipopt_options(options: dict) -> None:
    """Raise ``PlanningError`` naming why IPOPT refuses ``options`` (an unknown name, an invalid
    value, a linear solver it cannot load), found on a one-variable problem in milliseconds."""
    x = ca.SX.sym("x")
    try:
        check = ca.nlpsol("option_check", "ipopt", {"x": x, "f": (x - 1.0) ** 2},
                          {**{f"ipopt.{k}": v for k, v in options.items()},
                           "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False})
        check(x0=0.0)
    except RuntimeError as exc:
        raise PlanningError(f"ipopt_options {options}: "
                            f"{str(exc).strip().splitlines()[-1]}") from exc
    status = check.stats()["return_status"]  # a linear solver that does not load: at solve time
    if status == "Invalid_Option":
        raise PlanningError(f"ipopt_options {options}: IPOPT's status {status}")


def _worst_violation(built: _Nlp, x: np.ndarray, g: np.ndarray) -> str:
    """The constraint group with the largest violation at (x, g), for an error message."""
    nlp = built.nlp
    worst = ("none", 0.0, -1)
    for group in nlp.groups:
        sl = slice(group.start, group.stop)
        viol = np.maximum(np.maximum(nlp.lbg[sl] - g[sl], g[sl] - nlp.ubg[sl]), 0.0)
        if viol.size and viol.max() > worst[1]:
            worst = (group.name, float(viol.max()), int(np.argmax(viol)) // group.rows_per_item)
    bound = float(np.max(np.maximum(np.maximum(built.lbx - x, x - built.ubx), 0.0)))
    if bound > worst[1]:
        return f"most violated: variable bounds (by {bound:.3g})"
    if worst[2] < 0:
        return "no constraint is violated at the returned point"
    return f"most violated constraint group: {worst[0]} (by {worst[1]:.3g}, item {worst[2]})"


def _unpack(dyn: CasadiDynamics, layout: _Layout, x: np.ndarray, constrained: np.ndarray,
            curve: CubicSpline, stats: SolverStats) -> OptimalTrajectory:
    n, nz, k = layout.n_joints, layout.n_z, layout.n_grid
    off = layout.offsets()
    z_grid = x[off["z_grid"][0]:off["z_grid"][1]].reshape(k, nz)
    z_mid = x[off["z_mid"][0]:off["z_mid"][1]].reshape(k - 1, nz)
    dt = _DT_REF_S * x[off["dt"][0]:off["dt"][1]]
    t_grid = np.concatenate([[0.0], np.cumsum(dt[layout.stage_of_interval])])
    t_grid[layout.waypoint_index[1:]] = np.cumsum(dt * layout.intervals)

    def torques(zz):
        return np.asarray(dyn.rnea.map(zz.shape[0])(zz[:, :n].T, zz[:, n:2 * n].T,
                                                     zz[:, 2 * n:].T)).T

    speed = np.linalg.norm(np.asarray(dyn.tcp.map(k)(z_grid[:, :n].T, z_grid[:, n:2 * n].T)[2]),
                           axis=0)
    v_d = float(x[off["v_d"][0]]) if constrained.any() else float(speed.max())
    traj = OptimalTrajectory(
        speed_mps=v_d, stage_dt_s=dt, intervals_per_stage=layout.intervals.copy(),
        t_grid=t_grid, q_grid=z_grid[:, :n], qd_grid=z_grid[:, n:2 * n],
        qdd_grid=z_grid[:, 2 * n:], tau_grid=torques(z_grid), q_mid=z_mid[:, :n],
        qd_mid=z_mid[:, n:2 * n], qdd_mid=z_mid[:, 2 * n:], tau_mid=torques(z_mid),
        waypoint_index=layout.waypoint_index.copy(), speed_constrained=constrained.copy(),
        tcp_speed_grid_mps=speed, max_path_deviation_m=np.nan, stats=stats)
    q_dense = traj.sample(traj.dense_times(10)).q
    p_dense = np.asarray(dyn.tcp.map(q_dense.shape[0])(q_dense.T, np.zeros_like(q_dense.T))[0]).T
    deviation = float(np.max(distance_to_curve(curve, p_dense)))
    return replace(traj, max_path_deviation_m=deviation)

