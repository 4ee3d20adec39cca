"""``surface-finish waypoints``: joint waypoints of a finishing path on a part."""

from __future__ import annotations

import argparse

from baselines.cli.common import fail


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    from planners.programs import DEFAULT_WAYPOINT_COUNT
    from planners.robot import ROBOT_URDFS

    p = subparsers.add_parser(
        "waypoints", help="sample the finishing path on a part and solve IK to joint waypoints")
    p.add_argument("--robot", default="ur10", choices=sorted(ROBOT_URDFS))
    p.add_argument("--count", type=int, default=DEFAULT_WAYPOINT_COUNT,
                   help=f"number of waypoints (default: {DEFAULT_WAYPOINT_COUNT})")
    add_part_arguments(p)
    p.add_argument("--out", required=True, help="output .npy file, shape (count, 6) [rad]")
    p.set_defaults(func=run)


def add_part_arguments(p: argparse.ArgumentParser) -> None:
    """--workpiece, --placement, --units, --approach (shared by the part-taking commands)."""
    from planners.parts import BUILTIN_PARTS, DEFAULT_PART

    p.add_argument("--workpiece", default=DEFAULT_PART,
                   help=f"a built-in part ({' | '.join(BUILTIN_PARTS)}) or a file: mesh "
                        f"(.stl .obj .ply), scan (.xyz .csv .ply .npy N x 3) or height grid "
                        f"(.npz) (default: {DEFAULT_PART})")
    p.add_argument("--placement", type=float, nargs="+", default=None, metavar="V",
                   help="X Y Z [m] or X Y Z RX RY RZ [m, rad]: the part frame in the robot "
                        "base frame (default: the robot's default placement)")
    p.add_argument("--units", default="m", choices=("m", "mm"),
                   help="length unit of a part file (default: m)")
    p.add_argument("--approach", type=float, nargs=3, default=(0.0, 0.0, 1.0),
                   metavar=("AX", "AY", "AZ"),
                   help="approach direction in the part frame (default: 0 0 1)")
    p.add_argument("--grid-spacing", type=float, default=None, metavar="M",
                   help="node spacing of a .npy height grid [m] (a .npz grid carries its axes)")


def workpiece_from_args(args: argparse.Namespace):
    """The ``Workpiece`` the part arguments name (errors are ``ValueError``s)."""
    from surface_finish_env.config import SetupConfig
    from surface_finish_env.env import resolve_workpiece

    return resolve_workpiece(SetupConfig(
        robot=args.robot, workpiece=args.workpiece,
        placement=None if args.placement is None else tuple(args.placement), units=args.units,
        approach=tuple(args.approach), grid_spacing_m=args.grid_spacing))


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from baselines.files import OutputPathError, check_output_path, write_npy
    from planners.programs import UnreachableWaypointError, weave_waypoints
    from planners.robot import load_robot

    try:
        check_output_path(args.out, (".npy",), what="--out")
        robot = load_robot(args.robot)
        workpiece = workpiece_from_args(args)
        waypoints = weave_waypoints(robot, args.count, workpiece)
    except (UnreachableWaypointError, OutputPathError, ValueError) as exc:
        return fail("waypoints", exc)
    try:
        write_npy(args.out, waypoints.q)
    except OutputPathError as exc:  # the folder was writable at the check, not now
        return fail("waypoints", exc)
    length = float(np.linalg.norm(np.diff(waypoints.path.points_world, axis=0), axis=1).sum())
    print(f"{len(waypoints.q)} waypoints for {args.robot} on {workpiece.name} -> {args.out} "
          f"(path chord length {length:.3f} m, max IK residual "
          f"{waypoints.position_errors_m.max():.1e} m)")
    return 0
