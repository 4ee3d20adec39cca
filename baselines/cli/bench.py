"""``surface-finish bench``: env steps/s against the raw physics rate of the same model."""

from __future__ import annotations

import argparse
import json


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("bench", help="measure env throughput against raw mj_step")
    p.add_argument("--robot", default="ur10", choices=["ur10", "ur5"])
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--action", type=float, nargs=6, default=[0.0] * 6,
                   metavar="A", help="the fixed normalized action (default: zeros)")
    p.add_argument("--json", default=None, help="also write the figures to this JSON file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from surface_finish_env.benchmark import measure_throughput
    from surface_finish_env.env import SurfaceFinishEnv

    env = SurfaceFinishEnv(robot=args.robot)
    result = measure_throughput(env, np.array(args.action), steps=args.steps,
                                repeats=args.repeats)
    print(f"SurfaceFinish-v0 ({args.robot}), control {1 / env.dt:.0f} Hz, physics "
          f"{env.model.opt.timestep * 1e3:g} ms, {result.physics_substeps_per_env_step} "
          f"substeps per env step")
    print(f"  env steps/s          {result.env_steps_per_s:10.0f}   ({result.env_step_us:.1f} µs)")
    print(f"  raw mj_step/s        {result.raw_mj_step_per_s:10.0f}")
    print(f"  raw physics/env step {result.raw_physics_per_env_step_us:10.1f} µs")
    print(f"  env step / physics   {result.overhead_ratio:10.2f} x")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({**result.__dict__, "overhead_ratio": result.overhead_ratio}, f, indent=2)
    return 0
