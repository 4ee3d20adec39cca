"""``surface-finish export``: a plan as a program the arm runs (``baselines.robot_program``).

``--format csv`` writes ``time_s,q1_rad,…,q6_rad``, one row per control period from the plan's
first waypoint at rest to its last; ``--format urscript`` a URScript program that plays the same
rows with ``servoj`` inside ``force_mode`` at the force setpoint. ``PLAN`` is a ``surface-finish
plan`` output or ``finish``'s ``plan.npz``. The output is checked before the plan is read and
written atomically; a bad plan file is one line on stderr, exit 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from baselines.cli.common import add_field_argument, fail

FORMATS = {"csv": ".csv", "urscript": ".script"}
"""``--format`` → the suffix its ``--out`` must have."""


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    from surface_finish_env.config import SetupConfig

    p = subparsers.add_parser("export", help="a plan as a joint CSV or a URScript program",
                              description=__doc__)
    p.add_argument("plan", type=Path, metavar="PLAN", help="plan .npz (plan or finish)")
    p.add_argument("--format", choices=sorted(FORMATS), default="csv",
                   help="csv (default) or urscript")
    p.add_argument("--out", type=Path, required=True,
                   help="output file: .csv for csv, .script for urscript")
    add_field_argument(p, "--control-rate", SetupConfig, "control_rate_hz",
                       "rows per second, the arm's control rate [Hz]", type=float)
    add_field_argument(p, "--force", SetupConfig, "force_target_N",
                       "force_mode setpoint along the tool z axis [N] (urscript)", type=float)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import math

    from baselines.files import OutputPathError, check_output_path, write_text
    from baselines.robot_program import (
        PlanFileError,
        PlanFileTrajectory,
        joint_program_csv,
        sample_joint_program,
        urscript_program,
    )

    try:
        check_output_path(args.out, (FORMATS[args.format],), what="--out")
        for flag, value in (("--control-rate", args.control_rate_hz),
                            ("--force", args.force_target_N)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{flag} must be > 0, got {value}")
        trajectory = PlanFileTrajectory.load(args.plan)
        program = sample_joint_program(trajectory, 1.0 / args.control_rate_hz)
        text = (joint_program_csv(program) if args.format == "csv" else urscript_program(
            program, args.force_target_N, name=args.plan.name, robot=trajectory.robot,
            speed_mps=trajectory.speed_mps))
        write_text(args.out, text)
    except (OutputPathError, PlanFileError, ValueError) as exc:
        return fail("export", exc)
    print(f"{args.out}: {program.time_s.size} rows at {args.control_rate_hz:g} Hz, "
          f"{program.time_s[-1]:.3f} s")
    return 0
