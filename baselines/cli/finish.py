"""``surface-finish finish``: one command from a part to the simulated finished surface.

waypoints (a raster over the part's region, or the weave) → time-optimal plan (v_d on the
passes, the turns free below it) → the reference controller in the env, the plan as its task →
the removal map (Preston's law, ``surface_finish_env.removal``) and its figure. This module is
argument parsing and printing around ``baselines.finishing.finish_part`` and
``write_finish_outputs``, the same pipeline from Python.

``--out DIR`` receives ``waypoints.npy`` (N, 6) [rad]; ``plan.npz`` (the keys ``surface-finish
plan`` writes, plus those of ``PlannedTaskData``, so ``gym.make(..., task="DIR/plan.npz")`` runs it)
and ``plan.json``; ``rollout.npz`` (``time_s``, ``pad_tip_world_m`` (T, 3), ``in_contact``,
``normal_force_N``, ``on_pass``: true on the passes' stages, ``joint_position_rad`` (T, 6) [rad],
and more); ``removal_map.npz`` (``x_m``, ``y_m`` grid axes in the part's surface frame,
``depth_m`` (ny, nx), ``region_mask``, and more); ``removal_map.png``; ``trajectory.csv``
(``time_s,q1_rad,…,q6_rad``, one row per control period, 1/125 s) and ``program.script``, a
URScript program that plays it back with ``servoj`` inside ``force_mode``
(``baselines.robot_program``); and ``summary.json`` (flat keys; also written to ``--json``).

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
from pathlib import Path

from baselines.cli.common import fail, positive_int, unit_fraction


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    from baselines.cli.waypoints import add_part_arguments
    from baselines.finishing import FASTER_PIECES, PATTERNS, SOLVERS, FinishSettings
    from baselines.output_folder import OUTPUT_MARKER
    from planners.programs import TURN_SHAPES, RasterPattern
    from planners.robot import ROBOT_URDFS

    p = subparsers.add_parser("finish", help="part -> program -> plan -> simulated run -> "
                                             "removal map", description=__doc__)
    p.add_argument("--robot", default="ur10", choices=sorted(ROBOT_URDFS))
    add_part_arguments(p)
    p.add_argument("--pattern", default="raster", choices=PATTERNS,
                   help="raster over the region (default) or the paper's weave")
    defaults, settings = RasterPattern(), FinishSettings()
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
    p.add_argument("--gap-size", type=float, default=defaults.gap_size_m, metavar="M",
                   help="a scan's unmeasured spots up to this wide are finished over, wider "
                        "ones are holes [m] (default: the contact diameter, "
                        f"{defaults.gap_size:g} m)")
    p.add_argument("--fill-gaps", action="store_true", default=defaults.fill_gaps,
                   help="finish over every unmeasured spot of a scan, whatever its size (none "
                        "is a hole; docs/regions.md, \"Scan gaps\")")
    p.add_argument("--count", type=positive_int, default=None,
                   help=f"weave: number of waypoints (default: {settings.weave_count})")
    p.add_argument("--intervals-per-stage", type=positive_int,
                   default=settings.intervals_per_stage,
                   help=f"collocation intervals per stage (default {settings.intervals_per_stage})")
    p.add_argument("--torque-fraction", type=unit_fraction, default=settings.torque_fraction,
                   help=f"usable share of the URDF effort limits (default "
                        f"{settings.torque_fraction})")
    p.add_argument("--solver", default=settings.solver, choices=SOLVERS,
                   help="pieces (default): the program split at its turns, the pieces planned "
                        "side by side, one v_d (planners.trajectory.pieces; the tool stops in "
                        "the split turns), falling back to single with a warning where that "
                        "fails or the program has no turn to split; single: one problem")
    p.add_argument("--faster-pieces", default=settings.faster_pieces, choices=FASTER_PIECES,
                   help="with --solver pieces, the pieces planned faster than the slowest: "
                        "slowed (default) down to its v_d (no solve; their turns take longer), "
                        "or replanned at it (minimum T_f, one more solve each)")
    p.add_argument("--workers", type=positive_int, default=settings.workers,
                   help=f"pieces planned side by side in processes (default {settings.workers})")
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
    from baselines.finishing import FinishSettings, finish_part, write_finish_outputs
    from baselines.output_folder import check_output_folder, staged_output_folder
    from planners.errors import PlanningError
    from planners.programs import RasterError, RasterPattern, UnreachableWaypointError
    from planners.robot import load_robot

    errors = (OutputPathError, RasterError, UnreachableWaypointError, PlanningError, ValueError)
    try:  # every setting and output path before the first file
        check_output_folder(args.out, "finish", args.overwrite)
        if args.json is not None:
            check_output_path(args.json, (".json",), what="--json")
        if args.pattern == "weave" and args.step_over is not None:
            raise ValueError("--step-over applies to --pattern raster only")
        _check_address(args.address)
        settings = FinishSettings(
            pattern=args.pattern,
            raster=RasterPattern(step_over_m=args.step_over, margin_m=args.margin,
                                 direction_rad=args.direction, turn=args.turn,
                                 waypoint_spacing_m=args.waypoint_spacing,
                                 gap_size_m=args.gap_size, fill_gaps=args.fill_gaps),
            intervals_per_stage=args.intervals_per_stage, torque_fraction=args.torque_fraction,
            solver=args.solver, workers=args.workers, faster_pieces=args.faster_pieces,
            **({} if args.count is None else {"weave_count": args.count}))
        robot = load_robot(args.robot)
        workpiece = workpiece_from_args(args)
    except errors as exc:
        return fail("finish", exc)
    executor = None
    try:
        if args.address is not None:
            from baselines.ray_cluster import RayTaskExecutor

            executor = RayTaskExecutor(args.address)
        with staged_output_folder(args.out, "finish", args.overwrite) as stage:
            result = finish_part(robot, workpiece, settings, executor=executor,
                                 progress=lambda line: print(line, file=sys.stderr))
            write_finish_outputs(result, stage)
        if args.json is not None:
            write_json(args.json, result.summary)
    except errors as exc:
        return fail("finish", exc)
    finally:
        if executor is not None:
            executor.shutdown()
    summary = result.summary
    print(f"completion {summary['completion_rate']:.0f}, force RMSE on passes "
          f"{summary['force_rmse_N']:.3f} N, coverage {summary['coverage_fraction']:.3f}, "
          f"depth CoV {summary['removal_depth_cov']:.3f} ({args.out})")
    if summary["completion_rate"] < 1.0:
        print(f"surface-finish finish: the run stopped ({summary['termination_reason']}) at "
              f"{100.0 * summary['finished_fraction']:.1f} % of the path: the figures cover "
              "that part only", file=sys.stderr)
        return 1
    return 0


def _check_address(address: str | None) -> None:
    """Ray installed and ``address`` well-formed, before any work (``ValueError``)."""
    if address is None:
        return
    from baselines.ray_cluster import ScaleExtraMissingError, check_address, check_ray

    try:
        check_ray()
    except ScaleExtraMissingError as exc:
        raise ValueError(f"--address: {exc}") from exc
    check_address(address)
