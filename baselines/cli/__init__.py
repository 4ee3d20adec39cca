"""The ``surface-finish`` command line: one subcommand per module in this package.

Each module defines ``add_parser(subparsers)``, which registers its subcommand and sets
``func(args) -> int`` as the parser default. Heavy imports happen inside ``func``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

SUBCOMMANDS = ("waypoints", "plan", "bench", "evaluate", "demo", "train")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="surface-finish",
        description="Robotic surface finishing: waypoints, time-optimal planning, simulation.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f"baselines.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"baselines.cli.{name}":
                raise
            continue  # subcommand not built yet
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
