"""Benchmark: the path-parameter planner (``planners.trajectory.path_parameter``) against the
collocation planner (``plan_time_optimal``) on the same cases, with the same dense checks.

Cases: the UR10 blade weave (44 waypoints, and ``--sizes`` for scaling) and the UR5 blade
weave (7 waypoints). Each method: IPOPT iterations, wall time (best of ``--repeats``, warm
derivative cache: a first untimed run fills it), v_d, T_f, max path curvature (dense, where
the speed ≥ 5 % of v_d) and the dense checks of ``planners.trajectory.path_parameter.dense_checks``
(q̈ excess, tool-speed spread on the constant-speed stages, torque ratio, tube deviation,
waypoint error). Both planners run with the path curvature bounded (``CurvatureBound()``,
the smooth path) unless ``--no-curvature``.

    python benchmarks/bench_path_parameter.py [--sizes 7,44,100,200,400] [--ur5]
        [--skip-collocation] [--collocation-max-waypoints 44] [--repeats 2] [--fixed-ramp]
        [--free-interior-stages 3|all] [--json out.json]

Collocation is slow (UR10 44 with the curvature bound: ~73 s on the 2-core machine; 400:
minutes): ``--skip-collocation`` prints the reference figures measured before instead
(``REFERENCE``), and ``--collocation-max-waypoints`` skips it above a size.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass

import numpy as np

from planners.errors import PlanningError
from planners.parts import default_workpiece
from planners.programs import weave_waypoints
from planners.robot import load_robot
from planners.trajectory.collocation import CurvatureBound, plan_time_optimal
from planners.trajectory.path_parameter import (
    PathParameterOptions,
    dense_checks,
    plan_path_parameter,
)

# Collocation figures measured before on the 2-core machine (README "The planner",
# "Planning at program scale", bench_smooth_path.py): (wall [s], v_d [m/s]).
REFERENCE = {("ur10", 44, "curvature"): (72.7, 0.2508), ("ur10", 44, "default"): (8.9, 0.2508),
             ("ur10", 400, "default"): (339.0, 0.0780)}


@dataclass(frozen=True)
class Row:
    method: str
    robot: str
    n_waypoints: int
    status: str
    iterations: int
    wall_s: float
    wall_per_waypoint_s: float
    speed_mps: float
    duration_s: float
    max_curvature_per_m: float
    acceleration_excess: float
    speed_spread: float
    torque_ratio: float
    max_deviation_m: float
    waypoint_error_rad: float
    failures: str


def run(method: str, robot_name: str, count: int, repeats: int, curvature: bool,
        free_stages: int | None = PathParameterOptions.free_interior_stages) -> Row:
    """Plan ``count`` weave waypoints with ``method`` (best wall of ``repeats`` after one
    untimed warm-up run) and check the result densely."""
    robot = load_robot(robot_name)
    waypoints = weave_waypoints(robot, count, default_workpiece(robot_name)).q
    bound = CurvatureBound() if curvature else None

    def plan():
        if method == "path-parameter":
            return plan_path_parameter(robot, waypoints, options=PathParameterOptions(
                curvature_bound=bound, free_interior_stages=free_stages))
        return plan_time_optimal(robot, waypoints, curvature_bound=bound)

    walls = []
    try:
        traj = plan()  # warm-up: fills the derivative cache
        for _ in range(repeats):
            t0 = time.perf_counter()
            traj = plan()
            walls.append(time.perf_counter() - t0)
    except PlanningError as exc:
        return Row(method, robot_name, count, f"failed: {exc}", 0, np.nan, np.nan, np.nan,
                   np.nan, np.nan, np.nan, np.nan, np.nan, np.nan, np.nan, "solve failed")
    checks = dense_checks(robot, traj, waypoints)
    wall = min(walls)
    return Row(method, robot_name, count, traj.stats.status, traj.stats.iterations, wall,
               wall / count, traj.speed_mps, traj.duration_s, checks.max_curvature_per_m,
               checks.acceleration_excess, checks.speed_spread, checks.torque_ratio,
               checks.max_deviation_m, checks.waypoint_error_rad,
               "; ".join(checks.failures()) or "none")


def fixed_ramp_speeds(robot_name: str, count: int, grid: int = 200) -> tuple[float, float]:
    """The largest tool speed [m/s] reachable from rest at the end of the first stage, and
    from which the tool can stop over the last stage, on the FIXED ramp path of the
    planner's initial guess (the waypoint joint spline re-parametrized by the tool's arc
    length), by TOPP-RA (toppra) with the q̇ and q̈ limits: what v_d a fixed ramp path
    allows, against the optimized ramp's."""
    import toppra as ta

    from planners.trajectory.path_parameter import planner as pp
    from planners.trajectory.path_parameter.guess import arc_length_guess

    robot = load_robot(robot_name)
    waypoints = weave_waypoints(robot, count, default_workpiece(robot_name)).q
    problem = pp._make_problem(robot, waypoints, PathParameterOptions())
    guess = arc_length_guess(problem.dyn.tcp, waypoints, problem.curve(problem.curve.x),
                             problem.stage_lengths_m)
    vlim = np.stack([-robot.velocity_limits, robot.velocity_limits], axis=1)
    alim = np.stack([-robot.acceleration_limits, robot.acceleration_limits], axis=1)
    out = []
    for a, b, start in ((guess.waypoint_s[0], guess.waypoint_s[1], True),
                        (guess.waypoint_s[-2], guess.waypoint_s[-1], False)):
        s = np.linspace(a, b, 41)
        path = ta.SplineInterpolator(s, guess.spline(s))
        algo = ta.algorithm.TOPPRA([ta.constraint.JointVelocityConstraint(vlim),
                                    ta.constraint.JointAccelerationConstraint(alim)], path,
                                   gridpoints=np.linspace(a, b, grid))
        sets = algo.compute_reachable_sets(0.0, 0.0) if start else \
            algo.compute_controllable_sets(0.0, 0.0)
        x = sets[-1, 1] if start else sets[0, 1]  # ṡ² (s the tool's arc length: ṡ = speed)
        out.append(float(np.sqrt(max(x, 0.0))))
    return out[0], out[1]


def print_row(r: Row) -> None:
    print(f"{r.method:15s} {r.robot:5s} {r.n_waypoints:4d} {r.iterations:5d} {r.wall_s:8.2f} "
          f"{r.wall_per_waypoint_s:8.4f} {r.speed_mps:8.4f} {r.duration_s:7.3f} "
          f"{r.max_curvature_per_m:8.2f} {r.acceleration_excess:+7.2%} {r.speed_spread:7.2%} "
          f"{r.torque_ratio:6.3f} {r.max_deviation_m * 1e3:7.3f} {r.waypoint_error_rad:8.1e}  "
          f"{r.failures}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="44", help="UR10 weave sizes, e.g. 7,44,100,400")
    parser.add_argument("--ur5", action="store_true", help="also the UR5 blade, 7 waypoints")
    parser.add_argument("--skip-collocation", action="store_true")
    parser.add_argument("--collocation-max-waypoints", type=int, default=44)
    parser.add_argument("--repeats", type=int, default=2, help="timed runs (best kept)")
    parser.add_argument("--no-curvature", action="store_true", help="no curvature bound")
    parser.add_argument("--fixed-ramp", action="store_true",
                        help="also the v_d a fixed ramp path allows (TOPP-RA)")
    parser.add_argument("--free-interior-stages", default=str(
        PathParameterOptions.free_interior_stages),
        help="PathParameterOptions.free_interior_stages (an int, or 'all': the whole "
             "interior optimized); default %(default)s")
    parser.add_argument("--json", help="write the rows here")
    args = parser.parse_args()
    free_stages = None if args.free_interior_stages == "all" else int(args.free_interior_stages)
    curvature = not args.no_curvature
    cases = [("ur10", int(c)) for c in args.sizes.split(",")] + ([("ur5", 7)] if args.ur5
                                                                  else [])
    print("method          robot  wps iters   wall_s  s/wpt     v_d     T_f  kappa_max "
          "qdd_exc  spread torque dev_mm  wp_err  failures")
    rows = []
    for robot_name, count in cases:
        methods = ["path-parameter"]
        if not args.skip_collocation and count <= args.collocation_max_waypoints:
            methods.append("collocation")
        for method in methods:
            rows.append(r := run(method, robot_name, count, args.repeats, curvature,
                                 free_stages))
            print_row(r)
        if args.fixed_ramp:
            v_in, v_out = fixed_ramp_speeds(robot_name, count)
            print(f"fixed ramp path (TOPP-RA, q̇/q̈ limits) {robot_name} {count}: from rest "
                  f"{v_in:.4f} m/s, to rest {v_out:.4f} m/s -> v_d <= {min(v_in, v_out):.4f}")
        key = (robot_name, count, "curvature" if curvature else "default")
        if "collocation" not in methods and key in REFERENCE:
            wall, speed = REFERENCE[key]
            print(f"{'collocation*':15s} {robot_name:5s} {count:4d}       {wall:8.2f} "
                  f"{wall / count:8.4f} {speed:8.4f}   (* measured before, not rerun)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump([asdict(r) for r in rows], f, indent=2)


if __name__ == "__main__":
    main()
