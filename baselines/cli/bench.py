"""``surface-finish bench``: env steps/s against the raw physics rate of the same model."""

from __future__ import annotations

import argparse

from baselines.cli.common import fail, positive_int


def _finite_action(text: str) -> float:
    value = float(text)
    if not (value == value and abs(value) != float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    from planners.robot import ROBOT_URDFS

    p = subparsers.add_parser("bench", help="measure env throughput against raw mj_step")
    p.add_argument("--robot", default="ur10", choices=sorted(ROBOT_URDFS))
    p.add_argument("--workpiece", default=None,
                   help="a built-in part or a part file (default: the blade)")
    p.add_argument("--steps", type=positive_int, default=3000, help="env steps (default 3000)")
    p.add_argument("--repeats", type=positive_int, default=3,
                   help="runs, the best counts (default 3)")
    p.add_argument("--action", type=_finite_action, nargs=6, default=[0.0] * 6,
                   metavar="A", help="the fixed normalized action (default: zeros)")
    p.add_argument("--json", default=None, help="also write the figures to this JSON file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from baselines.files import OutputPathError, check_output_path, write_json
    from surface_finish_env.benchmark import measure_throughput
    from surface_finish_env.env import SurfaceFinishEnv

    try:
        if args.json:
            check_output_path(args.json, (".json",), what="--json")
        options = {} if args.workpiece is None else {"workpiece": args.workpiece,
                                                     "task": "waypoint-curve"}
        env = SurfaceFinishEnv(robot=args.robot, **options)
    except (OutputPathError, ValueError) as exc:
        return fail("bench", exc)
    result = measure_throughput(env, np.array(args.action), steps=args.steps,
                                repeats=args.repeats)
    print(f"SurfaceFinish-v1 ({args.robot}, {env.task.workpiece.name}), control "
          f"{1 / env.dt:.0f} Hz, physics {env.model.opt.timestep * 1e3:g} ms, "
          f"{result.physics_substeps_per_env_step} substeps per env step")
    print(f"  env steps/s          {result.env_steps_per_s:10.0f}   ({result.env_step_us:.1f} µs)")
    print(f"  raw mj_step/s        {result.raw_mj_step_per_s:10.0f}")
    print(f"  raw physics/env step {result.raw_physics_per_env_step_us:10.1f} µs")
    print(f"  env step / physics   {result.overhead_ratio:10.2f} x")
    if args.json:
        write_json(args.json, {**result.__dict__, "overhead_ratio": result.overhead_ratio})
    return 0
