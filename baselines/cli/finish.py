"""``surface-finish finish``: one command from a part to the simulated finished surface.

waypoints (a raster over the part's region, or the weave) → time-optimal plan (v_d on the
passes, the turns free below it) → the reference controller in the env, the plan as its task →
the removal map (Preston's law, ``surface_finish_env.removal``) and its figure.

``--out DIR`` receives ``waypoints.npy`` (N, 6) [rad]; ``plan.npz`` (the keys ``surface-finish
plan`` writes, plus those of ``PlannedTaskData``, so ``gym.make(..., task="DIR/plan.npz")`` runs it)
and ``plan.json``; ``rollout.npz`` (``time_s``, ``pad_tip_world_m`` (T, 3), ``in_contact``,
``normal_force_N``, ``on_pass``: true on the passes' stages, and more); ``removal_map.npz``
(``x_m``, ``y_m`` grid axes in the part's surface frame, ``depth_m`` (ny, nx), ``region_mask``, and
more); ``removal_map.png``; ``trajectory.csv`` (``time_s,q1_rad,…,q6_rad``, one row per control
period, 1/125 s) and ``program.script``, a URScript program that plays it back with ``servoj``
inside ``force_mode`` (``baselines.robot_program``); and ``summary.json`` (flat keys; also
written to ``--json``).

``--out`` is a new folder, an empty one, or one ``finish`` filled before (it holds the marker
file ``baselines.output_folder.OUTPUT_MARKER``); another non-empty folder is refused unless
``--overwrite``. The files are built in a temporary folder beside it and moved into place when
all are written, so a failed or interrupted run (Ctrl-C: exit 130) leaves ``--out`` as it was.
Every setting, ``--out`` and ``--json`` are checked before any work. Bad input, an unreachable
program or a failed solve: one line on stderr, exit 2. A run that stops before the end of the
path (``termination_reason`` in the summary, e.g. ``joint_limit``): every file is written, one
line on stderr says where it stopped, exit 1.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from baselines.cli.common import fail, positive_int, unit_fraction

PATTERNS = ("raster", "weave")
SOLVERS = ("pieces", "single")


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    from baselines.cli.waypoints import add_part_arguments
    from baselines.output_folder import OUTPUT_MARKER
    from planners.programs import TURN_SHAPES, RasterPattern
    from planners.robot import ROBOT_URDFS

    p = subparsers.add_parser("finish", help="part -> program -> plan -> simulated run -> "
                                             "removal map", description=__doc__)
    p.add_argument("--robot", default="ur10", choices=sorted(ROBOT_URDFS))
    add_part_arguments(p)
    p.add_argument("--pattern", default="raster", choices=PATTERNS,
                   help="raster over the region (default) or the paper's weave")
    defaults = RasterPattern()
    p.add_argument("--step-over", type=float, default=None, metavar="M",
                   help=f"raster step-over on the surface [m] (default: (1 - "
                        f"{defaults.overlap}) x the contact diameter = {defaults.step_over:g} m)")
    p.add_argument("--margin", type=float, default=defaults.margin_m, metavar="M",
                   help=f"pass points this far from the part's edge [m] (default: "
                        f"{defaults.margin_m})")
    p.add_argument("--direction", type=float, default=None, metavar="RAD",
                   help="pass direction from the surface frame's x axis [rad] (default: the "
                        "longer of the part's x and y extents)")
    p.add_argument("--turn", default=defaults.turn, choices=TURN_SHAPES,
                   help=f"turn shape between passes (default: {defaults.turn})")
    p.add_argument("--waypoint-spacing", type=float, default=defaults.waypoint_spacing_m,
                   metavar="M", help=f"max waypoint distance on a pass [m] (default: "
                                     f"{defaults.waypoint_spacing_m})")
    p.add_argument("--count", type=positive_int, default=None,
                   help="weave: number of waypoints (default: the weave's 44)")
    p.add_argument("--intervals-per-stage", type=positive_int, default=6,
                   help="collocation intervals per stage (default 6)")
    p.add_argument("--torque-fraction", type=unit_fraction, default=0.7,
                   help="usable share of the URDF effort limits (default 0.7)")
    p.add_argument("--solver", default=SOLVERS[0], choices=SOLVERS,
                   help="pieces (default): the program split at its turns, the pieces planned "
                        "side by side, one v_d (planners.program_planning; the tool stops in "
                        "the split turns), falling back to single with a warning where that "
                        "fails or the program has no turn to split; single: one problem")
    p.add_argument("--workers", type=positive_int, default=2,
                   help="pieces planned side by side in processes (default 2)")
    p.add_argument("--address", default=None, metavar="ADDRESS",
                   help="plan the pieces as Ray tasks on this cluster (auto | HOST:PORT | "
                        "ray://HOST:PORT | local; pip install -e \".[scale]\"), the same plan "
                        "as the local processes; default: local processes (--workers)")
    p.add_argument("--out", required=True, type=Path,
                   help="output folder: new, empty, or one finish made before (it holds "
                        f"{OUTPUT_MARKER}); built beside it and moved into place at the end")
    p.add_argument("--overwrite", action="store_true",
                   help="write into a non-empty folder finish did not make, replacing its files "
                        "of the same names")
    p.add_argument("--json", type=Path, default=None, help="also write the summary here")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from baselines.cli.waypoints import workpiece_from_args
    from baselines.files import OutputPathError, check_output_path, write_json
    from baselines.output_folder import check_output_folder, staged_output_folder
    from planners.errors import PlanningError
    from planners.programs import RasterError, RasterPattern, UnreachableWaypointError
    from planners.robot import load_robot

    t_start = time.perf_counter()
    errors = (OutputPathError, RasterError, UnreachableWaypointError, PlanningError, ValueError)
    try:  # every setting and output path before the first file
        check_output_folder(args.out, "finish", args.overwrite)
        if args.json is not None:
            check_output_path(args.json, (".json",), what="--json")
        if args.pattern == "weave" and args.step_over is not None:
            raise ValueError("--step-over applies to --pattern raster only")
        if args.address is not None:  # Ray installed, the address well-formed
            from baselines.sweep import ScaleExtraMissingError, check_address, check_ray

            try:
                check_ray()
            except ScaleExtraMissingError as exc:
                raise ValueError(f"--address: {exc}") from exc
            check_address(args.address)
        pattern = (RasterPattern(step_over_m=args.step_over, margin_m=args.margin,
                                 direction_rad=args.direction, turn=args.turn,
                                 waypoint_spacing_m=args.waypoint_spacing)
                   if args.pattern == "raster" else None)
        robot = load_robot(args.robot)
        workpiece = workpiece_from_args(args)
    except errors as exc:
        return fail("finish", exc)
    try:
        with staged_output_folder(args.out, "finish", args.overwrite) as stage:
            summary = _finish(args, robot, workpiece, pattern, stage, t_start)
        if args.json is not None:
            write_json(args.json, summary)
    except errors as exc:
        return fail("finish", exc)
    print(f"completion {summary['completion_rate']:.0f}, force RMSE on passes "
          f"{summary['force_rmse_N']:.3f} N, coverage {summary['coverage_fraction']:.3f}, "
          f"depth CoV {summary['removal_depth_cov']:.3f} ({args.out})")
    if summary["completion_rate"] < 1.0:
        print(f"surface-finish finish: the run stopped ({summary['termination_reason']}) at "
              f"{100.0 * summary['finished_fraction']:.1f} % of the path: the figures cover "
              "that part only", file=sys.stderr)
        return 1
    return 0


def _program(args, robot, workpiece, pattern):
    """The joint waypoints, the pass flag of each stage, the pass count and the step-over."""
    import numpy as np

    from planners.programs import DEFAULT_WAYPOINT_COUNT, raster_waypoints, weave_waypoints

    print(f"[1/4] {args.pattern} program on {workpiece.name} ...", file=sys.stderr)
    if pattern is not None:
        program = raster_waypoints(robot, workpiece, pattern)
        return (program.q, program.raster.stage_on_pass(), program.raster.n_passes,
                program.raster.step_over_m)
    weave = weave_waypoints(robot, args.count or DEFAULT_WAYPOINT_COUNT, workpiece)
    return weave.q, np.ones(len(weave.q) - 1, dtype=bool), 1, float("nan")


def _finish(args, robot, workpiece, pattern, out: Path, t_start: float) -> dict:
    """Program → plan → run → removal, every file written into ``out`` (the staged folder);
    returns the summary."""
    import numpy as np

    from baselines.files import write_json, write_npy, write_npz

    q, stage_on_pass, n_passes, step_over = _program(args, robot, workpiece, pattern)
    print(f"      {len(q)} waypoints, {n_passes} passes, {int(stage_on_pass.sum())} pass "
          f"stages of {len(q) - 1}", file=sys.stderr)
    write_npy(out / "waypoints.npy", q)
    traj, plan_wall, solver, n_pieces = _plan(args, robot, q, stage_on_pass)
    _write_plan(out, robot, traj, q, args.torque_fraction, write_npz, write_json)
    write_robot_program(out, traj, args.robot, workpiece.name)
    stage_time = np.diff(traj.t_grid[traj.waypoint_index])
    turn_time = float(stage_time[~stage_on_pass].sum())
    print(f"      v_d = {traj.speed_mps:.4f} m/s on the passes, T = {traj.duration_s:.2f} s "
          f"(turns {turn_time:.2f} s), {traj.stats.iterations} iterations, "
          f"{plan_wall:.1f} s", file=sys.stderr)

    print("[3/4] reference controller in the env ...", file=sys.stderr)
    t_run = time.perf_counter()
    rollout, env, metrics = _rollout(args, out / "plan.npz", q, stage_on_pass)
    run_wall = time.perf_counter() - t_run
    write_npz(out / "rollout.npz", **{k: v for k, v in rollout.items() if k != "path_error_m"})

    print("[4/4] removal map ...", file=sys.stderr)
    removal, model, rm = _removal(args, env, workpiece, rollout, out, traj.speed_mps, n_passes)
    summary = {
        "n_waypoints": int(len(q)),
        "n_passes": int(n_passes),
        "step_over_m": step_over,
        "path_length_m": float(env.task.path.length_m),
        "speed_mps": float(traj.speed_mps),
        "duration_s": float(traj.duration_s),
        "turn_time_s": turn_time,
        "plan_wall_s": plan_wall,
        "plan_solver": solver,
        "plan_pieces": n_pieces,
        "run_wall_s": run_wall,
        "total_wall_s": time.perf_counter() - t_start,
        **metrics,
        "coverage_fraction": rm["coverage_fraction"],
        "removal_depth_mean_m": rm["removal_depth_mean_m"],
        "removal_depth_cov": rm["removal_depth_cov"],
        "removed_volume_m3": rm["removed_volume_m3"],
        "preston_coefficient": model.preston_coefficient_m2_per_N,
        **{k: v for k, v in rm.items() if k not in (
            "coverage_fraction", "removal_depth_mean_m", "removal_depth_cov",
            "removed_volume_m3")},
        "pressure_distribution": model.pressure,
        "pattern": args.pattern,
        "workpiece": workpiece.name,
        "robot": args.robot,
    }
    write_json(out / "summary.json", summary)
    return summary


def write_robot_program(out: Path, traj, robot: str, name: str) -> None:
    """``trajectory.csv`` and ``program.script`` (URScript) of the plan, at the env's control
    period and force setpoint (``baselines.robot_program``)."""
    from baselines.files import write_text
    from baselines.robot_program import joint_program_csv, sample_joint_program, urscript_program
    from surface_finish_env.config import SetupConfig

    setup = SetupConfig()
    program = sample_joint_program(traj, 1.0 / setup.control_rate_hz)
    write_text(out / "trajectory.csv", joint_program_csv(program))
    write_text(out / "program.script", urscript_program(
        program, setup.force_target_N, name=name, robot=robot, speed_mps=traj.speed_mps))


def _removal(args, env, workpiece, rollout, out: Path, speed_mps: float, n_passes: int):
    """The Preston removal map of the run, written to ``out`` with its figure."""
    import numpy as np

    from baselines.files import write_npz
    from baselines.plots import removal_figure
    from surface_finish_env.removal import (
        RemovalMap,
        RemovalModel,
        accumulate_removal,
        removal_metrics,
    )

    contact = env.config.contact
    model = RemovalModel(contact_spot_radius_m=contact.contact_spot_radius_m,
                         spindle_speed_rad_s=contact.spindle_speed_rad_s)
    removal = RemovalMap.over(workpiece, model, margin_m=args.margin if args.pattern == "raster"
                              else 0.0)
    tips = np.vstack([rollout["start_tip_world_m"][None], rollout["pad_tip_world_m"]])
    accumulate_removal(removal, workpiece, tips, rollout["normal_force_N"],
                       rollout["in_contact"], env.dt, progress=True)
    write_npz(out / "removal_map.npz", x_m=removal.x_m, y_m=removal.y_m, depth_m=removal.depth_m,
              region_mask=removal.region_mask, margin_mask=removal.margin_mask,
              cell_area_m2=removal.cell_area_m2)
    removal_figure(removal, workpiece, str(out / "removal_map.png"),
                   workpiece.to_local(tips), title=f"{workpiece.name}: {args.pattern}, "
                   f"{n_passes} passes, v_d {speed_mps:.3f} m/s")
    return removal, model, removal_metrics(removal)


def _plan(args, robot, q, stage_on_pass):
    from planners.errors import PlanningError
    from planners.program_planning import plan_program_in_pieces, split_at_turns
    from planners.trajectory_optimization import nlp_variable_count, plan_time_optimal

    n_var = nlp_variable_count(robot.nq, len(q) - 1, args.intervals_per_stage)
    options = dict(intervals_per_stage=args.intervals_per_stage,
                   torque_fraction=args.torque_fraction)
    t0 = time.perf_counter()
    pieces = split_at_turns(stage_on_pass)
    if args.solver == "pieces" and pieces.n_pieces >= 2:
        print(f"[2/4] time-optimal plan in {pieces.n_pieces} pieces (split at the turns): "
              f"{len(q) - 1} stages x {args.intervals_per_stage} intervals, {n_var} variables "
              f"in all, " + (f"{args.workers} at a time" if args.address is None
                             else f"as Ray tasks at {args.address}") + " ...", file=sys.stderr)
        executor = None
        if args.address is not None:
            from baselines.ray_tasks import RayTaskExecutor

            executor = RayTaskExecutor(args.address)
        try:
            traj = plan_program_in_pieces(
                robot, q, stage_on_pass, workers=args.workers, executor=executor,
                pieces=pieces, progress=lambda line: print(f"      {line}", file=sys.stderr),
                **options)
            return traj, time.perf_counter() - t0, "pieces", pieces.n_pieces
        except PlanningError as exc:
            print(f"      warning: planning in pieces failed ({exc}); planning the program as "
                  f"one problem", file=sys.stderr)
        finally:
            if executor is not None:
                executor.shutdown()
    elif args.solver == "pieces":
        print("      the program has no turn to split it at: planned as one problem",
              file=sys.stderr)
    print(f"[2/4] time-optimal plan: {len(q) - 1} stages x {args.intervals_per_stage} "
          f"intervals, {n_var} variables ...", file=sys.stderr)
    traj = plan_time_optimal(robot, q, constant_speed_stages=stage_on_pass,
                             progress=lambda line: print(f"      {line}", file=sys.stderr),
                             **options)
    return traj, time.perf_counter() - t0, "single", 1


def _write_plan(out: Path, robot, traj, q, torque_fraction, write_npz, write_json) -> None:
    """plan.npz: ``surface-finish plan``'s keys and ``PlannedTaskData``'s (the env's task)."""
    points, axes = traj.cartesian_samples(robot)
    path = traj.cartesian_path(robot)
    path_points = path.position(path.position_spline.x)  # as `plan`: equal arc-length samples
    dense = traj.sample(traj.dense_times(10))
    write_npz(
        out / "plan.npz", t_grid=traj.t_grid, q_grid=traj.q_grid, qd_grid=traj.qd_grid,
        qdd_grid=traj.qdd_grid, tau_grid=traj.tau_grid, q_mid=traj.q_mid, qd_mid=traj.qd_mid,
        qdd_mid=traj.qdd_mid, waypoint_index=traj.waypoint_index,
        speed_constrained=traj.speed_constrained, t_dense=dense.t, q_dense=dense.q,
        qd_dense=dense.qd, qdd_dense=dense.qdd, path_points=path_points,
        robot=robot.name, speed_mps=traj.speed_mps, trajectory_points_world=points,
        trajectory_axes_world=axes, waypoints_q=q, duration_s=traj.duration_s,
        torque_fraction=torque_fraction, max_path_deviation_m=traj.max_path_deviation_m,
        curvature_bounded=False)  # planned with eq. 7 only: the env follows the waypoint curve
    write_json(out / "plan.json", {
        "success": traj.stats.success, "solver_status": traj.stats.status,
        "iterations": traj.stats.iterations, "solves": traj.stats.solves,
        "speed_mps": traj.speed_mps, "duration_s": traj.duration_s,
        "solve_time_s": traj.stats.solve_time_s, "build_time_s": traj.stats.build_time_s,
        "n_variables": traj.stats.n_variables, "n_constraints": traj.stats.n_constraints,
        "torque_fraction": torque_fraction, "max_path_deviation_m": traj.max_path_deviation_m,
        "robot": robot.name, "n_waypoints": int(traj.waypoint_index.size),
        "speed_constrained_points": int(traj.speed_constrained.sum())})


def _rollout(args, plan_file: Path, q, stage_on_pass):
    """The reference controller on the plan's task: per-step records, the env, and the
    tracking metrics on the passes (in contact, the ramping end stages excluded)."""
    import numpy as np
    from tqdm.auto import tqdm

    from baselines.policies import reference_policy
    from surface_finish_env.env import SurfaceFinishEnv

    env = SurfaceFinishEnv(robot=args.robot, workpiece=args.workpiece,
                           placement=None if args.placement is None else tuple(args.placement),
                           units=args.units, approach=tuple(args.approach), task=str(plan_file))
    policy = reference_policy(env)
    obs, info = env.reset(seed=0)
    start_tip = np.asarray(info["pad_tip_world_m"], dtype=float).copy()
    keys = ("time_s", "normal_force_N", "filtered_normal_force_N", "in_contact",
            "path_error_m", "progress")
    rec: dict[str, list] = {k: [] for k in (*keys, "pad_tip_world_m")}
    state, first = None, np.ones(1, dtype=bool)
    bar = tqdm(total=int(np.ceil(env.time_limit_s / env.dt)), desc="rollout", leave=False,
               file=sys.stderr)
    while True:
        action, state = policy.predict(obs, state=state, episode_start=first)
        first = np.zeros(1, dtype=bool)
        obs, _, terminated, truncated, info = env.step(action)
        for k in keys:
            rec[k].append(info[k])
        rec["pad_tip_world_m"].append(np.asarray(info["pad_tip_world_m"], dtype=float).copy())
        bar.update()
        if terminated or truncated:
            break
    bar.close()
    out = {k: np.asarray(v) for k, v in rec.items()}
    # arc length of the waypoints along the path: chord sums scaled to the path's length
    chords = np.linalg.norm(np.diff(np.array([env.robot.tcp_pose(qi).translation for qi in q]),
                                    axis=0), axis=1)
    s_wp = np.concatenate([[0.0], np.cumsum(chords)]) * env.task.path.length_m / chords.sum()
    arc = out["progress"] * env.task.path.length_m
    stage = np.clip(np.searchsorted(s_wp, arc, side="right") - 1, 0, len(stage_on_pass) - 1)
    on_pass = stage_on_pass[stage]
    out["on_pass"] = on_pass
    out["start_tip_world_m"] = start_tip
    steady = on_pass & out["in_contact"].astype(bool) & (stage > 0) & (
        stage < len(stage_on_pass) - 1)

    def rms(x):
        return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")

    metrics = {
        "completion_rate": float(bool(info.get("is_success"))),
        "termination_reason": info["termination_reason"],
        "finished_fraction": float(info["finished_fraction"]),
        "force_rmse_N": rms(out["filtered_normal_force_N"][steady] - env.force_target_N),
        "force_rmse_raw_N": rms(out["normal_force_N"][steady] - env.force_target_N),
        "path_rmse_m": rms(out["path_error_m"][steady]),
        "path_max_on_passes_m": float(out["path_error_m"][steady].max()) if steady.any()
        else float("nan"),
        "contact_fraction_on_passes": float(out["in_contact"][on_pass].mean())
        if on_pass.any() else float("nan"),
        "sim_time_s": float(out["time_s"][-1]),
    }
    return out, env, metrics
