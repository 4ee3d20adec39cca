"""What the subcommands share: one-line errors with exit status 2, defaults read from the
dataclasses that own them, and the choices the constants list."""

from __future__ import annotations

import argparse
import sys
from dataclasses import MISSING, fields
from typing import Any

EXIT_BAD_INPUT = 2
"""Exit status for bad input or a failed solve (the message names the cause)."""


def fail(command: str, error: BaseException | str) -> int:
    """Print ``surface-finish COMMAND: message`` on one line to stderr; return 2."""
    message = str(error).strip().replace("\n", " ")
    print(f"surface-finish {command}: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def check_workpiece(robot: str, workpiece: str | None) -> None:
    """Load ``workpiece`` (a built-in name or a part file) as every env of the run will, so a
    bad one is a named ``ValueError`` before any output or training (None: the default part)."""
    if workpiece is None:
        return
    from surface_finish_env.config import SetupConfig
    from surface_finish_env.env import resolve_workpiece

    resolve_workpiece(SetupConfig(robot=robot, workpiece=workpiece))


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def check_seed(seed: int, flag: str) -> None:
    """``ValueError`` naming ``flag`` unless ``seed`` >= 0: episodes are seeded through
    numpy's ``SeedSequence``, which refuses negative seeds."""
    if seed < 0:
        raise ValueError(f"{flag} must be >= 0 (numpy's SeedSequence takes no negative "
                         f"seed), got {seed}")


def unit_fraction(text: str) -> float:
    """An argparse type: a share in (0, 1], e.g. of the URDF effort limits."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number in (0, 1], got {text!r}") from None
    if not 0.0 < value <= 1.0:  # NaN fails this too
        raise argparse.ArgumentTypeError(f"must be in (0, 1], got {value}")
    return value


def field_default(cls: type, name: str) -> Any:
    """The default of dataclass field ``name`` of ``cls`` (its one home)."""
    for f in fields(cls):
        if f.name == name:
            if f.default is not MISSING:
                return f.default
            if f.default_factory is not MISSING:
                return f.default_factory()
            raise ValueError(f"{cls.__name__}.{name} has no default")
    raise ValueError(f"{cls.__name__} has no field {name!r}")


def add_field_argument(parser: argparse.ArgumentParser, flag: str, cls: type, name: str,
                       help: str, **kwargs: Any) -> None:
    """``parser.add_argument(flag, ...)`` with the default of ``cls.name`` and
    "(default: ...)" appended to ``help``."""
    default = field_default(cls, name)
    parser.add_argument(flag, default=default, dest=name,
                        help=f"{help} (default: {default})", **kwargs)


def choices_text(values: Any) -> str:
    """``a | b | c`` for help strings."""
    return " | ".join(str(v) for v in values)


def add_schedule_arguments(p: argparse.ArgumentParser, training_settings: type,
                           evaluation_note: str = "") -> None:
    """--learning-starts, --eval-every, --eval-episodes, --checkpoint-every: the training
    schedule, with the defaults of ``training_settings`` (``TrainingSettings``)."""
    t = training_settings
    add_field_argument(p, "--learning-starts", t, "learning_starts",
                       "off-policy: random steps before learning", type=int)
    add_field_argument(p, "--eval-every", t, "eval_every_steps",
                       f"env steps between periodic evaluations{evaluation_note}", type=int)
    add_field_argument(p, "--eval-episodes", t, "eval_episodes",
                       "episodes per periodic evaluation (best/ is chosen on them)", type=int)
    add_field_argument(p, "--checkpoint-every", t, "checkpoint_every_steps",
                       "env steps between checkpoints", type=int)
