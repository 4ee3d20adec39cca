"""The ``surface-finish`` command line: one subcommand per module in this package.

Each module defines ``add_parser(subparsers)``, which registers its subcommand and sets
``func(args) -> int`` as the parser default. Heavy imports (CasADi solves, MuJoCo models,
torch) happen inside ``func``; ``add_parser`` imports only the constants its choices come from.
Exit status: 0 on success, 2 on bad input or a failed solve (one line on stderr naming the
cause), 130 after Ctrl-C (within a second, worker processes ended, no file half-written).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from baselines.video import select_gl_backend

SUBCOMMANDS = ("waypoints", "plan", "export", "finish", "bench", "evaluate", "demo", "train",
               "sweep")


def build_parser() -> argparse.ArgumentParser:
    select_gl_backend()  # before any subcommand imports MuJoCo (it reads MUJOCO_GL once)
    parser = argparse.ArgumentParser(
        prog="surface-finish",
        description="Robotic surface finishing: waypoints, time-optimal planning, simulation.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"baselines.cli.{name}").add_parser(sub)
    return parser


EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C (128 + SIGINT, as a shell reports it)."""


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:  # every output file is atomic: none is left half-written
        print(f"surface-finish {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
