"""``surface-finish waypoints``: joint waypoints of the finishing path on the blade."""

from __future__ import annotations

import argparse
import sys


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "waypoints", help="sample the finishing path on the blade and solve IK to joint waypoints")
    p.add_argument("--robot", default="ur10", choices=["ur10", "ur5"])
    p.add_argument("--count", type=int, default=44, help="number of waypoints (default 44)")
    p.add_argument("--out", required=True, help="output .npy file, shape (count, 6) [rad]")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from planners.parts import default_workpiece
    from planners.programs import UnreachableWaypointError, weave_waypoints
    from planners.robot import load_robot

    robot = load_robot(args.robot)
    try:
        waypoints = weave_waypoints(robot, args.count, default_workpiece(args.robot))
    except (UnreachableWaypointError, ValueError) as exc:
        print(f"surface-finish waypoints: {exc}", file=sys.stderr)
        return 2
    np.save(args.out, waypoints.q)
    length = float(np.linalg.norm(np.diff(waypoints.path.points_world, axis=0), axis=1).sum())
    print(f"{len(waypoints.q)} waypoints for {args.robot} -> {args.out} "
          f"(path chord length {length:.3f} m, max IK residual "
          f"{waypoints.position_errors_m.max():.1e} m)")
    return 0
