"""``surface-finish plan``: the time-optimal trajectory through joint waypoints (docs/paper.md
§2-4).

Writes the grid solution, dense eq. 12 samples and the arc-length Cartesian path to ``--out``
(.npz) and an optional JSON summary, each atomically; both paths are checked before the solve.
Bad input or a failed solve: one line on stderr, exit 2; Ctrl-C: exit 130, nothing written. The
problem's size is printed first, then a progress line (solve, iteration, T_f, elapsed) about
every second on stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from baselines.cli.common import fail, positive_int, unit_fraction

METHODS = ("collocation", "path-parameter")
"""``--method``: the planners of the same problem (the first is the default)."""


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "plan", help="time-optimal constant-speed trajectory through joint waypoints",
        description=__doc__)
    parser.add_argument("--robot", choices=("ur10", "ur5"), default="ur10")
    parser.add_argument("--method", choices=METHODS, default=METHODS[0],
                        help="collocation (default): the paper's multi-stage Hermite-Simpson "
                             "problem (plan_time_optimal), the reference; path-parameter: the "
                             "constant-speed stages in the tool's arc length, the interior "
                             "held on the waypoint spline away from the ramps on long "
                             "programs (plan_path_parameter, docs/path_parameter.md)")
    parser.add_argument("--curvature-bound", choices=("on", "off"), default=None,
                        help="on: the TCP path's curvature bounded (CurvatureBound: the smooth "
                             "path); off: eq. 7 and the tube only (a path with corners). "
                             "Default: the method's own, off for collocation, on for "
                             "path-parameter (which plans ~100 waypoints and more only off)")
    parser.add_argument("--waypoints", type=Path, required=True,
                        help="joint waypoints, .npy of shape (N+1, 6) [rad]")
    parser.add_argument("--torque-fraction", type=unit_fraction, default=0.7,
                        help="usable share of the URDF effort limits (default 0.7)")
    parser.add_argument("--intervals-per-stage", type=positive_int, default=10,
                        help="collocation intervals per stage n_p, --method collocation "
                             "(default 10)")
    parser.add_argument("--path-tolerance", type=_tolerance, default=1e-3,
                        help="max TCP distance from the waypoint curve [m] (default 0.001; "
                             "'none' disables)")
    parser.add_argument("--end-stages", choices=("ramp", "strict"), default="ramp",
                        help="ramp: first/last stage with speed <= v_d (default); strict: "
                             "speed = v_d everywhere except the two rest nodes")
    parser.add_argument("--midpoint-torque", choices=("on-violation", "always"),
                        default="on-violation",
                        help="torque bounds at interval midpoints: added (and solved again) "
                             "when the grid-bounded solution violates one (default), or always")
    parser.add_argument("--no-jit-cache", action="store_true",
                        help="compile the derivative code afresh instead of reusing the cache")
    parser.add_argument("--dense-per-interval", type=positive_int, default=10,
                        help="eq. 12 samples per grid interval in the output (default 10)")
    parser.add_argument("--out", type=Path, required=True,
                        help="output .npz (the suffix is required, never appended)")
    parser.add_argument("--json", type=Path, default=None, help="summary JSON")
    parser.add_argument("--verbose", action="store_true", help="print IPOPT's log")
    parser.set_defaults(func=run)


def _plan_path_parameter(args: argparse.Namespace, robot, waypoints, progress):
    """``plan_path_parameter`` with the options the command line sets (the rest its
    defaults, its own knots per stage among them)."""
    from planners.errors import PlanningError
    from planners.trajectory.path_parameter import PathParameterOptions, plan_path_parameter

    if args.path_tolerance is None or args.end_stages != "ramp":
        raise PlanningError("--method path-parameter needs a --path-tolerance and the ramp end "
                            "stages (or --method collocation)")
    options = PathParameterOptions(torque_fraction=args.torque_fraction,
                                   path_tolerance_m=args.path_tolerance,
                                   jit_cache=not args.no_jit_cache, verbose=args.verbose,
                                   **_curvature_bound(args))
    try:
        return plan_path_parameter(robot, waypoints, options=options, progress=progress)
    except PlanningError as exc:
        if options.curvature_bound is None or "IPOPT failed" not in str(exc):
            raise
        raise PlanningError(f"{exc} (with the curvature bound; long programs plan with "
                            "--curvature-bound off, docs/path_parameter.md)") from exc


def _curvature_bound(args: argparse.Namespace) -> dict:
    """``curvature_bound=`` as ``--curvature-bound`` says (``CurvatureBound()`` or ``None``);
    not given: nothing, so that the method's own default holds."""
    from planners.trajectory.collocation import CurvatureBound

    if args.curvature_bound is None:
        return {}
    return {"curvature_bound": CurvatureBound() if args.curvature_bound == "on" else None}


def _print_progress(line: str) -> None:
    print(f"  {line}", file=sys.stderr, flush=True)


def _tolerance(text: str) -> float | None:
    return None if text.lower() == "none" else float(text)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from baselines.files import OutputPathError, check_output_path, write_json, write_npz
    from baselines.robot_program import plan_file_arrays
    from planners.errors import PlanningError
    from planners.robot import load_robot
    from planners.trajectory.collocation import nlp_variable_count, plan_time_optimal

    try:
        check_output_path(args.out, (".npz",), what="--out")
        if args.json is not None:
            check_output_path(args.json, (".json",), what="--json")
    except OutputPathError as exc:
        return fail("plan", exc)
    robot = load_robot(args.robot)
    try:
        try:
            waypoints = np.load(args.waypoints, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise PlanningError(f"cannot read waypoints {args.waypoints}: {exc}") from exc
        if waypoints.ndim != 2 or waypoints.shape[0] < 2:
            raise PlanningError(f"waypoints {args.waypoints}: expected (N+1, {robot.nq}) with "
                                f"N >= 1, got shape {waypoints.shape}")
        if args.method == "collocation":
            n_variables = nlp_variable_count(robot.nq, waypoints.shape[0] - 1,
                                             args.intervals_per_stage)
            print(f"planning {waypoints.shape[0]} waypoints, {waypoints.shape[0] - 1} stages x "
                  f"{args.intervals_per_stage} intervals: {n_variables} variables",
                  file=sys.stderr)
        else:
            print(f"planning {waypoints.shape[0]} waypoints, {waypoints.shape[0] - 1} stages, "
                  "in the path parameter", file=sys.stderr)
        progress = None if args.verbose else _print_progress
        if args.method == "path-parameter":
            traj = _plan_path_parameter(args, robot, waypoints, progress)
        else:
            traj = plan_time_optimal(
                robot, waypoints, intervals_per_stage=args.intervals_per_stage,
                torque_fraction=args.torque_fraction, path_tolerance_m=args.path_tolerance,
                ramp_end_stages=args.end_stages == "ramp", midpoint_torque=args.midpoint_torque,
                jit_cache=not args.no_jit_cache, verbose=args.verbose, progress=progress,
                **_curvature_bound(args))
        path = traj.cartesian_path(robot)
    except PlanningError as exc:
        return fail("plan", exc)
    summary = {
        "success": traj.stats.success,
        "solver_status": traj.stats.status,
        "iterations": traj.stats.iterations,
        "solves": traj.stats.solves,
        "speed_mps": traj.speed_mps,
        "duration_s": traj.duration_s,
        "solve_time_s": traj.stats.solve_time_s,
        "build_time_s": traj.stats.build_time_s,
        "n_variables": traj.stats.n_variables,
        "n_constraints": traj.stats.n_constraints,
        "torque_fraction": args.torque_fraction,
        "tcp_offset_m": robot.tool.tcp_offset_m.tolist(),
        "velocity_limits": robot.velocity_limits.tolist(),
        "acceleration_limits": robot.acceleration_limits.tolist(),
        "max_path_deviation_m": traj.max_path_deviation_m,
        "path_tolerance_m": args.path_tolerance,
        "end_stages": args.end_stages,
        "method": args.method,
        "curvature_bound": args.curvature_bound or "the method's default",
        "robot": args.robot,
        "n_waypoints": int(traj.waypoint_index.size),
        "path_length_m": path.length_m,
    }
    try:
        write_npz(args.out, **plan_file_arrays(traj, path, args.robot,
                                                args.dense_per_interval))
        if args.json is not None:
            write_json(args.json, summary)
    except OutputPathError as exc:
        return fail("plan", exc)
    print(f"v_d = {traj.speed_mps:.4f} m/s, T = {traj.duration_s:.3f} s, "
          f"{traj.stats.iterations} iterations, {traj.stats.status}")
    return 0
