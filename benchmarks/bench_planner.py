"""Benchmark of the multi-stage time-optimal planner (docs/paper.md §2).

For the task's waypoints (``planners.programs.weave_waypoints``): 44 on the UR10's
blade and 7 on the UR5's:

1. build time, IPOPT iterations, solve wall, total wall, v_d; each case twice: ``cold`` (an
   empty cache of compiled derivative code: the first plan for a robot on a machine compiles
   it) and ``warm`` (the cache the cold run filled: any later plan for that robot and grid);
2. peer: the largest constant tool speed on the FIXED clamped cubic joint spline through the
   same waypoints (the optimizer's initial guess) with the same limits. Interior stages in closed
   form (constant tool speed v: q̇ = q'(s) v, q̈ = q''(s) v², τ = g + v² (RNEA(q, q', q'') − g),
   s the TCP arc length); the first / last stage are ramps as in the optimizer, their limit from
   TOPP-RA (toppra) reachability: the largest speed reachable from rest at the end of the first
   stage and the largest speed at the start of the last stage from which the tool can stop;
3. independent Pinocchio checks on dense eq. 12 samples between knots: worst torque, velocity
   and acceleration excess over the limits, spread of the tool speed where it is imposed, the
   waypoint error and the deviation from the waypoint curve.

    python benchmarks/bench_planner.py [--json results.json] [--quick] [--knots-only]

With ``--scaling`` instead: the scaling table, the UR10 blade weave at each count of ``--sizes``
(default 7,44,100,200,400; e.g. ``--sizes 7,44,100`` for a run of a few minutes), each with a
warm derivative cache (filled by a first one-iteration solve): variables, IPOPT iterations and
status, build, solve, total, solve per waypoint and v_d; ``--reference``: each size also with
MUMPS's automatic ordering (the former default) beside it; ``--max-solve-s`` skips the sizes
after the first whose solve exceeded it. On the task cases and the scaling table,
``--ipopt-option NAME=VALUE`` (repeatable) tries an IPOPT setting on top of the planner's (the
README's "tried, not adopted" figures).

    python benchmarks/bench_planner.py --scaling [--sizes 7,44,100,200,400] [--reference] \
        [--knots-only] [--ipopt-option NAME=VALUE ...]

With ``--programs`` instead: raster programs on the UR10 blade at each of ``--margins`` (128 to
765 waypoints; ``--parts`` and ``--robots`` for the other built-in parts and the UR5), each
planned in pieces (``planners.trajectory.pieces``, ``--workers`` side by side) and, up to
``--single-max-waypoints``, as one problem (IPOPT's wall time limited by
``--single-max-s``): waypoints, passes, pieces, variables, iterations, solves, status, total,
total per waypoint, v_d, T_f, turn time and the dense q̈ and speed checks.

    python benchmarks/bench_planner.py --programs [--margins 0.10,0.06,0.04,0.02] [--json F] \
        [--faster-pieces slowed,replanned] [--single-max-waypoints 450] \
        [--parts blade,saddle,dome,cylinder] [--robots ur10,ur5]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import pinocchio as pin
import toppra as ta

from planners.errors import PlanningError
from planners.parts.catalog import BUILTIN_PARTS
from planners.robot import ROBOT_URDFS, RobotModel, load_robot
from planners.trajectory import OptimalTrajectory
from planners.trajectory.collocation import (
    check_ipopt_options,
    plan_time_optimal,
    spline_guess,
)
from planners.trajectory.pieces import FASTER_PIECES

TORQUE_FRACTION = 0.7


@dataclass(frozen=True)
class BenchRow:
    case: str
    cache: str  # cold: derivative code compiled in this run; warm: loaded from the cache
    n_waypoints: int
    n_variables: int
    build_s: float
    iterations: int
    solve_s: float
    total_s: float
    speed_mps: float
    duration_s: float
    peer_speed_mps: float
    peer_interior_mps: float
    peer_ramp_in_mps: float
    peer_ramp_out_mps: float
    ratio: float
    torque_excess_dense: float  # max |τ| / (fraction · effort) − 1 on dense samples
    velocity_excess_dense: float  # max |q̇| / limit − 1
    acceleration_excess_dense: float  # max |q̈| / limit − 1
    speed_spread_grid: float  # (max − min) / v_d of ‖J_v q̇‖ at constrained grid points
    speed_spread_dense: float  # same on dense samples inside the constrained stages
    waypoint_error_rad: float
    max_path_deviation_m: float


# --- waypoints -----------------------------------------------------------------------------

def blade_case(robot: RobotModel, count: int) -> tuple[str, np.ndarray]:
    """The task's waypoints: ``count`` points of the finishing path on the blade."""
    from planners.parts import default_workpiece
    from planners.programs import weave_waypoints

    return f"{robot.name} blade", weave_waypoints(robot, count, default_workpiece(robot.name)).q


# --- peer: constant tool speed on the fixed joint spline -----------------------------------

class _SplinePath(ta.interpolator.AbstractGeometricPath):
    """toppra view of a piece [t0, t1] of a scipy spline in its own time parameter."""

    def __init__(self, spline, t0: float, t1: float):
        self._spline, self._interval = spline, np.array([t0, t1])

    def __call__(self, path_positions, order=0):
        return self._spline(path_positions, order)

    @property
    def dof(self) -> int:
        return int(self._spline.c.shape[-1])

    @property
    def path_interval(self) -> np.ndarray:
        return self._interval

    @property
    def waypoints(self):
        return None


def peer_speed(robot: RobotModel, waypoints: np.ndarray, samples_per_stage: int = 400):
    """(v_peer, v_interior, v_ramp_in, v_ramp_out) [m/s] on the fixed joint spline."""
    tau_max = TORQUE_FRACTION * robot.effort_limits
    guess = spline_guess(robot, waypoints, tau_max)
    spline, knots = guess.spline, guess.knot_times_s
    model, data, fid = robot.model, robot.new_data(), robot.tcp_frame_id
    n_stages = knots.size - 1
    v_interior = np.inf
    if n_stages > 2:
        t = np.linspace(knots[1], knots[-2], samples_per_stage * (n_stages - 2))
        for q, qd, qdd in zip(spline(t), spline(t, 1), spline(t, 2), strict=True):
            pin.forwardKinematics(model, data, q, qd, qdd)
            pin.updateFramePlacements(model, data)
            jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            vel = jac @ qd
            acc = pin.getFrameClassicalAcceleration(model, data, fid,
                                                    pin.LOCAL_WORLD_ALIGNED).linear
            s_dot = np.linalg.norm(vel)
            s_ddot = vel @ acc / s_dot
            dq = qd / s_dot  # q'(s)
            ddq = (qdd - dq * s_ddot) / s_dot**2  # q''(s)
            g = pin.computeGeneralizedGravity(model, data, q)
            a = pin.rnea(model, data, q, dq, ddq) - g  # τ = g + v² a
            bounds = [np.min(robot.velocity_limits / np.maximum(np.abs(dq), 1e-12)) ** 2,
                      np.min(robot.acceleration_limits / np.maximum(np.abs(ddq), 1e-12))]
            room = np.where(a > 0, tau_max - g, tau_max + g) / np.maximum(np.abs(a), 1e-12)
            v_interior = min(v_interior, np.sqrt(min(min(bounds), np.min(room))))

    def constraints():
        vlim = np.stack([-robot.velocity_limits, robot.velocity_limits], axis=1)
        alim = np.stack([-robot.acceleration_limits, robot.acceleration_limits], axis=1)
        tlim = np.stack([-tau_max, tau_max], axis=1)

        def inv_dyn(q, qd, qdd):
            return pin.rnea(model, data, np.asarray(q), np.asarray(qd), np.asarray(qdd))

        return [ta.constraint.JointVelocityConstraint(vlim),
                ta.constraint.JointAccelerationConstraint(alim),
                ta.constraint.JointTorqueConstraint(inv_dyn, tlim, np.zeros(robot.nq))]

    def tool_speed(t: float, x: float) -> float:  # x = (dt_spline / dt)²
        jac = robot.tcp_jacobian_world(spline(t), data)[:3]
        return float(np.sqrt(max(x, 0.0)) * np.linalg.norm(jac @ spline(t, 1)))

    grid = samples_per_stage // 2
    first = ta.algorithm.TOPPRA(constraints(), _SplinePath(spline, knots[0], knots[1]),
                                gridpoints=np.linspace(knots[0], knots[1], grid))
    reach = first.compute_reachable_sets(0.0, 0.0)
    v_in = tool_speed(knots[1], reach[-1, 1])
    last = ta.algorithm.TOPPRA(constraints(), _SplinePath(spline, knots[-2], knots[-1]),
                               gridpoints=np.linspace(knots[-2], knots[-1], grid))
    ctrl = last.compute_controllable_sets(0.0, 0.0)
    v_out = tool_speed(knots[-2], ctrl[0, 1])
    return min(v_interior, v_in, v_out), v_interior, v_in, v_out


# --- independent verification ----------------------------------------------------------------

def verify(robot: RobotModel, traj: OptimalTrajectory, waypoints: np.ndarray) -> dict:
    data = robot.new_data()
    tau_max = TORQUE_FRACTION * robot.effort_limits
    t = traj.dense_times(10)
    s = traj.sample(t)
    tau = np.array([pin.rnea(robot.model, data, *x) for x in zip(s.q, s.qd, s.qdd, strict=True)])
    speed = np.array([np.linalg.norm(robot.tcp_jacobian_world(q, data)[:3] @ qd)
                      for q, qd in zip(s.q, s.qd, strict=True)])
    mask = traj.speed_constrained
    if mask.any():
        t0, t1 = traj.t_grid[mask][0], traj.t_grid[mask][-1]
        inside = (t >= t0) & (t <= t1)
        grid_spread = np.ptp(traj.tcp_speed_grid_mps[mask]) / traj.speed_mps
        dense_spread = np.ptp(speed[inside]) / traj.speed_mps
    else:
        grid_spread = dense_spread = float("nan")
    q_wp = traj.sample(traj.t_grid[traj.waypoint_index]).q
    return {
        "torque_excess_dense": float(np.max(np.abs(tau) / tau_max) - 1.0),
        "velocity_excess_dense": float(np.max(np.abs(s.qd) / robot.velocity_limits) - 1.0),
        "acceleration_excess_dense": float(np.max(np.abs(s.qdd) / robot.acceleration_limits)
                                           - 1.0),
        "speed_spread_grid": float(grid_spread),
        "speed_spread_dense": float(dense_spread),
        "waypoint_error_rad": float(np.max(np.abs(q_wp - waypoints))),
    }


def run_case(case: str, robot: RobotModel, waypoints: np.ndarray, cache: str,
             cache_dir: str, peer: tuple[float, float, float, float],
             between_knots: bool = True, ipopt_options: dict | None = None) -> BenchRow:
    """Plan once (``cache``: cold or warm in ``cache_dir``); ``peer``: ``peer_speed``'s result;
    ``ipopt_options``: IPOPT options on top of the planner's (a trial of a setting)."""
    t0 = time.perf_counter()
    traj = plan_time_optimal(robot, waypoints, torque_fraction=TORQUE_FRACTION,
                             jit_cache=cache_dir, between_knots=between_knots,
                             ipopt_options=ipopt_options)
    total = time.perf_counter() - t0
    v_peer, v_int, v_in, v_out = peer
    st = traj.stats
    return BenchRow(case, cache, len(waypoints), st.n_variables, st.build_time_s, st.iterations,
                    st.solve_time_s, total, traj.speed_mps, traj.duration_s, v_peer, v_int, v_in,
                    v_out, traj.speed_mps / v_peer, max_path_deviation_m=traj.max_path_deviation_m,
                    **verify(robot, traj, waypoints))


@dataclass(frozen=True)
class ScalingRow:
    ordering: str  # MUMPS fill-reducing ordering: "amf" (the planner's) or "auto" (MUMPS's)
    n_waypoints: int
    n_variables: int
    iterations: int
    status: str
    build_s: float
    solve_s: float
    total_s: float
    solve_per_waypoint_s: float
    speed_mps: float
    duration_s: float


def scaling_table(sizes: list[int], max_solve_s: float = 600.0,
                  reference: bool = False, between_knots: bool = True,
                  ipopt_options: dict | None = None) -> list[ScalingRow]:
    """The UR10 blade weave at each count in ``sizes`` (warm cache), smallest first; with
    ``reference`` each also with MUMPS's automatic ordering (the planner's former default);
    ``between_knots=False``: q̈ and the tool speed bounded at the knots only; ``ipopt_options``:
    IPOPT options on top of the planner's (a trial of a setting)."""
    from planners.programs import weave_waypoints

    robot = load_robot("ur10")
    rows = []
    with tempfile.TemporaryDirectory() as cache_dir:
        first = weave_waypoints(robot, 7).q  # fills the cache: the code depends on the robot only
        plan_time_optimal(robot, first, torque_fraction=TORQUE_FRACTION, jit=True,
                          jit_cache=cache_dir, max_iterations=1, require_success=False)
        slow = False
        for count in sorted(sizes):
            waypoints = weave_waypoints(robot, count).q
            for ordering in ("amf", "auto") if reference else ("amf",):
                options = dict(ipopt_options or {})
                if ordering == "auto":
                    options["mumps_pivot_order"] = 7
                t0 = time.perf_counter()
                traj = plan_time_optimal(robot, waypoints, torque_fraction=TORQUE_FRACTION,
                                         jit=True, jit_cache=cache_dir, ipopt_options=options,
                                         between_knots=between_knots, require_success=False)
                total = time.perf_counter() - t0
                st = traj.stats
                rows.append(r := ScalingRow(
                    ordering, count, st.n_variables, st.iterations, st.status, st.build_time_s,
                    st.solve_time_s, total, st.solve_time_s / count, traj.speed_mps,
                    traj.duration_s))
                print(f"{r.n_waypoints:5d} {ordering:5s} {r.n_variables:7d} {r.iterations:5d} "
                      f"{r.build_s:7.2f} {r.solve_s:8.2f} {r.total_s:8.2f} "
                      f"{r.solve_per_waypoint_s:8.4f} {r.speed_mps:8.5f} {r.duration_s:8.4f}  "
                      f"{r.status}", flush=True)
                slow = slow or st.solve_time_s > max_solve_s
            if slow:
                break
    return rows


@dataclass(frozen=True)
class ProgramRow:
    robot: str
    part: str
    solver: str  # "single" (one problem) or "pieces" (planners.trajectory.pieces)
    faster_pieces: str  # pieces: FASTER_PIECES mode ("" for single)
    margin_m: float
    n_waypoints: int
    n_passes: int
    n_pieces: int
    n_variables: int
    iterations: int
    solves: int
    status: str
    total_s: float
    solve_per_waypoint_s: float
    speed_mps: float
    duration_s: float
    turn_time_s: float
    acceleration_excess_dense: float
    speed_spread_dense: float  # on the constant-speed intervals only


def program_table(margins: list[float], intervals: int, workers: int, single_max_s: float,
                  single_max_waypoints: int, faster_pieces: tuple[str, ...] = ("slowed",),
                  parts: tuple[str, ...] = ("blade",), robots: tuple[str, ...] = ("ur10",)
                  ) -> list[ProgramRow]:
    """Raster programs (default pattern, ``margins`` from the part's edge) on each of
    ``parts`` at each robot's default placement, each planned in pieces (once per mode of
    ``faster_pieces``) and, up to ``single_max_waypoints``, as one problem (IPOPT's wall time
    limited to ``single_max_s``)."""
    from planners.parts import default_workpiece
    from planners.programs import RasterPattern, raster_waypoints
    from planners.trajectory.pieces import plan_program_in_pieces, split_at_turns

    rows = []
    for robot_name, part, margin in ((r, p, m) for r in robots for p in parts for m in margins):
        robot = load_robot(robot_name)
        program = raster_waypoints(robot, default_workpiece(robot_name, part),
                                   RasterPattern(margin_m=margin))
        q, flags = program.q, program.raster.stage_on_pass()
        pieces = split_at_turns(flags)
        runs = [("pieces", pieces.n_pieces, mode) for mode in faster_pieces]
        if len(q) <= single_max_waypoints:
            runs.append(("single", 1, ""))
        for solver, n_pieces, mode in runs:
            t0 = time.perf_counter()
            if solver == "pieces":
                traj = plan_program_in_pieces(robot, q, flags, workers=workers, pieces=pieces,
                                              intervals_per_stage=intervals,
                                              torque_fraction=TORQUE_FRACTION,
                                              faster_pieces=mode)
            else:
                traj = plan_time_optimal(robot, q, intervals_per_stage=intervals,
                                         torque_fraction=TORQUE_FRACTION,
                                         constant_speed_stages=flags, require_success=False,
                                         ipopt_options={"max_wall_time": single_max_s})
            total = time.perf_counter() - t0
            st = traj.stats
            stage_time = np.diff(traj.t_grid[traj.waypoint_index])
            excess, spread = _program_dense_checks(robot, traj)
            rows.append(r := ProgramRow(
                robot_name, part, solver, mode, margin, len(q), program.raster.n_passes,
                n_pieces, st.n_variables, st.iterations, st.solves, st.status, total,
                total / len(q), traj.speed_mps, traj.duration_s,
                float(stage_time[~flags].sum()), excess, spread))
            print(f"{r.robot:5s} {r.part:9s} {r.margin_m:6.3f} {r.n_waypoints:5d} "
                  f"{r.n_passes:4d} "
                  f"{r.solver + ('/' + mode if mode else ''):16s} "
                  f"{r.n_pieces:4d} {r.n_variables:7d} {r.iterations:6d} {r.solves:4d} "
                  f"{r.total_s:8.1f} {r.solve_per_waypoint_s:8.4f} {r.speed_mps:8.5f} "
                  f"{r.duration_s:8.3f} {r.turn_time_s:7.3f} {r.acceleration_excess_dense:6.3f} "
                  f"{r.speed_spread_dense:7.4f}  {r.status}", flush=True)
    return rows


def _program_dense_checks(robot: RobotModel, traj: OptimalTrajectory) -> tuple[float, float]:
    """max |q̈| / limit − 1 and the tool speed's (max − min) / v_d on the constant-speed
    intervals, Pinocchio on 10 samples of eq. 12 per interval."""
    data = robot.new_data()
    t = traj.dense_times(10)
    s = traj.sample(t)
    k = np.clip(np.searchsorted(traj.t_grid, t, side="right") - 1, 0, traj.t_grid.size - 2)
    steady = (traj.speed_constrained[:-1] & traj.speed_constrained[1:])[k]
    speed = np.array([np.linalg.norm(robot.tcp_jacobian_world(q, data)[:3] @ qd)
                      for q, qd in zip(s.q[steady], s.qd[steady], strict=True)])
    excess = float(np.max(np.abs(s.qdd) / robot.acceleration_limits) - 1.0)
    return excess, float(np.ptp(speed) / traj.speed_mps) if speed.size else float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None, help="write the rows as JSON here")
    parser.add_argument("--quick", action="store_true", help="only the 7-waypoint UR5 case")
    parser.add_argument("--scaling", action="store_true",
                        help="the scaling table (UR10 blade weave at each of --sizes) instead")
    parser.add_argument("--sizes", type=_sizes, default=[7, 44, 100, 200, 400],
                        help="waypoint counts of the scaling table, comma-separated "
                             "(default 7,44,100,200,400)")
    parser.add_argument("--max-solve-s", type=float, default=600.0,
                        help="scaling table: stop after a size whose solve took longer")
    parser.add_argument("--reference", action="store_true",
                        help="scaling table: each size also with MUMPS's automatic ordering "
                             "(the planner's former default) beside it")
    parser.add_argument("--ipopt-option", action="append", type=_ipopt_option, default=[],
                        metavar="NAME=VALUE",
                        help="an IPOPT option on top of the planner's, e.g. "
                             "linear_solver=spral (repeatable; a trial, not a default; the "
                             "task cases and the scaling table)")
    parser.add_argument("--knots-only", action="store_true",
                        help="plan with q̈ and the tool speed bounded at the knots only (the "
                             "paper's eq. 10; between_knots=False)")
    parser.add_argument("--programs", action="store_true",
                        help="the program table (raster programs on the UR10 blade at each of "
                             "--margins, in pieces and as one problem) instead")
    parser.add_argument("--margins", type=_margins, default=[0.10, 0.06, 0.04, 0.02],
                        help="program table: raster margins [m], comma-separated (default "
                             "0.10,0.06,0.04,0.02: 128 to 765 waypoints)")
    parser.add_argument("--intervals-per-stage", type=int, default=4,
                        help="program table: n_p (default 4, as docs/finishing.md)")
    parser.add_argument("--workers", type=int, default=2,
                        help="program table: pieces planned side by side (default 2)")
    parser.add_argument("--single-max-s", type=float, default=600.0,
                        help="program table: IPOPT wall-time limit of the one-problem solve")
    parser.add_argument("--parts", default=("blade",), type=_names_of(BUILTIN_PARTS),
                        help="program table: comma-separated built-in parts (e.g. "
                             "blade,saddle,dome,cylinder; default blade)")
    parser.add_argument("--robots", default=("ur10",), type=_names_of(ROBOT_URDFS),
                        help="program table: comma-separated robots, each at its default "
                             "placement (e.g. ur10,ur5; default ur10)")
    parser.add_argument("--faster-pieces", default=("slowed",), type=_names_of(FASTER_PIECES),
                        help="program table: comma-separated modes of plan_program_in_pieces's "
                             "faster_pieces, each a run (e.g. slowed,replanned)")
    parser.add_argument("--single-max-waypoints", type=int, default=450,
                        help="program table: larger programs are planned in pieces only")
    args = parser.parse_args(argv)
    trial = dict(args.ipopt_option)
    if args.programs and trial:
        parser.error("--ipopt-option: the task cases and the scaling table only")
    try:
        if trial:
            check_ipopt_options(trial)
    except PlanningError as exc:
        parser.error(f"--ipopt-option: {exc}")
    if args.programs:
        print(f"{'robot':5s} {'part':9s} {'margin':>6s} {'N+1':>5s} {'pass':>4s} "
              f"{'solver':16s} {'pcs':>4s} "
              f"{'vars':>7s} {'iter':>6s} {'slv':>4s} {'total':>8s} {'tot/wp':>8s} "
              f"{'v_d':>8s} {'T':>8s} {'turns':>7s} {'qdd_x':>6s} {'spread':>7s}  status")
        rows = program_table(args.margins, args.intervals_per_stage, args.workers,
                             args.single_max_s, args.single_max_waypoints,
                             args.faster_pieces, args.parts, args.robots)
        print("rasters (default pattern), IPOPT + MUMPS with the planner's defaults "
              "(bounds between knots); times [s] wall on this machine, v_d [m/s]; turns: time "
              "in the turns [s]; qdd_x: max |q̈|/limit - 1 and spread: (max-min)/v_d of the tool "
              "speed on the constant-speed intervals, dense samples")
        _write_rows(args.json, rows)
        return 0
    if args.scaling:
        print(f"{'N+1':>5s} {'order':5s} {'vars':>7s} {'iter':>5s} {'build':>7s} "
              f"{'solve':>8s} {'total':>8s} {'solve/wp':>8s} {'v_d':>8s} {'T':>8s}  status")
        rows = scaling_table(args.sizes, args.max_solve_s, args.reference,
                             not args.knots_only, trial)
        print("UR10 blade weave, IPOPT + MUMPS (order: its fill-reducing ordering, amf the "
              "planner's, auto MUMPS's own choice), warm derivative cache, "
              f"{'knots only' if args.knots_only else 'bounds between knots'}"
              f"{'; IPOPT options ' + str(trial) if trial else ''}; times [s] wall, v_d [m/s]")
        _write_rows(args.json, rows)
        return 0
    cases = []
    if not args.quick:
        ur10 = load_robot("ur10")
        name, wp = blade_case(ur10, 44)
        cases.append((name, ur10, wp))
    ur5 = load_robot("ur5")
    name, wp = blade_case(ur5, 7)
    cases.append((name, ur5, wp))
    rows = []
    with tempfile.TemporaryDirectory() as cache_dir:
        for case in cases:
            peer = peer_speed(*case[1:])  # the fixed spline's: the same for both runs
            rows += [run_case(*case, cache, cache_dir, peer, not args.knots_only, trial)
                     for cache in ("cold", "warm")]
    header = (f"{'case':16s} {'cache':5s} {'N+1':>4s} {'vars':>6s} {'build':>6s} {'iter':>5s} "
              f"{'solve':>6s} {'total':>6s} {'v_d':>7s} {'T':>6s} {'v_peer':>7s} {'ratio':>6s} "
              f"{'tau_x':>7s} {'spread':>8s} {'wp_err':>8s} {'dev':>8s}")
    print(header)
    for r in rows:
        print(f"{r.case:16s} {r.cache:5s} {r.n_waypoints:4d} {r.n_variables:6d} {r.build_s:6.2f} "
              f"{r.iterations:5d} {r.solve_s:6.2f} {r.total_s:6.2f} {r.speed_mps:7.4f} "
              f"{r.duration_s:6.3f} {r.peer_speed_mps:7.4f} {r.ratio:6.3f} "
              f"{r.torque_excess_dense:7.3f} {r.speed_spread_dense:8.2e} "
              f"{r.waypoint_error_rad:8.1e} {r.max_path_deviation_m:8.2e}")
    if trial:
        print(f"IPOPT options on top of the planner's: {trial}")
    print("times [s], speeds [m/s]; tau_x: max |tau|/(0.7 effort) - 1 on dense samples "
          "(< 0: inside); spread: (max-min)/v_d of the tool speed on dense samples of the "
          "constant-speed stages; dev: max distance from the waypoint curve [m]")
    for r in rows[::2]:
        print(f"{r.case}: peer interior {r.peer_interior_mps:.4f}, ramp-in "
              f"{r.peer_ramp_in_mps:.4f}, ramp-out {r.peer_ramp_out_mps:.4f} m/s; grid speed "
              f"spread {r.speed_spread_grid:.1e}; q̇ excess {r.velocity_excess_dense:.3f}, "
              f"q̈ excess {r.acceleration_excess_dense:.3f}")
    _write_rows(args.json, rows)
    return 0


def _write_rows(file: str | None, rows: list) -> None:
    """The table's rows as JSON, if a file was asked for."""
    if file:
        with open(file, "w") as fh:
            json.dump([asdict(r) for r in rows], fh, indent=2)


def _sizes(text: str) -> list[int]:
    try:
        sizes = [int(x) for x in text.split(",") if x.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--sizes: comma-separated ints, got {text!r}") from exc
    if not sizes or min(sizes) < 2:
        raise argparse.ArgumentTypeError(f"--sizes: counts >= 2, got {text!r}")
    return sizes


def _ipopt_option(text: str) -> tuple[str, int | float | str]:
    """``NAME=VALUE`` → (name, value as int, else float, else the string)."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip() or not value.strip():
        raise argparse.ArgumentTypeError(f"--ipopt-option: NAME=VALUE, got {text!r}")
    for cast in (int, float):
        try:
            return name.strip(), cast(value)
        except ValueError:
            pass
    return name.strip(), value.strip()


def _names_of(allowed) -> Callable[[str], tuple[str, ...]]:
    """An argparse type: comma-separated names, each one of ``allowed`` (else the parser's
    error, before any planning)."""
    def parse(text: str) -> tuple[str, ...]:
        names = tuple(n.strip() for n in text.split(","))
        bad = [n for n in names if n not in allowed]
        if bad:
            raise argparse.ArgumentTypeError(f"{bad} not among {sorted(allowed)}")
        return names
    return parse


def _margins(text: str) -> list[float]:
    try:
        margins = [float(x) for x in text.split(",") if x.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--margins: comma-separated floats, got {text!r}"
                                         ) from exc
    if not margins or min(margins) <= 0.0:
        raise argparse.ArgumentTypeError(f"--margins: positive margins [m], got {text!r}")
    return margins


if __name__ == "__main__":
    raise SystemExit(main())

