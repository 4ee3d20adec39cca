"""An output folder that a command fills completely or not at all.

A command that writes several files into ``--out DIR`` (``surface-finish finish``) builds
them in a temporary folder beside ``DIR`` and moves them into place only when every one is
written, so a failed or interrupted run leaves ``DIR`` as it was. ``DIR`` may be new, empty,
or one the same command filled before (it holds the marker file ``OUTPUT_MARKER``); any other
non-empty folder is refused unless ``overwrite``, and then only the command's own file names
are replaced in it (the user's other files stay, and no marker is added, so the next run asks
for ``overwrite`` again).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
from collections.abc import Iterator
from pathlib import Path

from baselines.files import OutputPathError, check_output_dir, check_writable_folder

OUTPUT_MARKER = ".surface-finish-output"
"""File that marks a folder as made by a surface-finish command (its text: the command)."""


def check_output_folder(path: str | Path, command: str, overwrite: bool = False) -> Path:
    """``path`` as a ``Path`` if ``command`` may fill it (module docstring); else an
    ``OutputPathError`` naming why: a file in the way, a missing or unwritable parent
    folder, or a non-empty folder the command did not make (without ``overwrite``)."""
    target = check_output_dir(path, what="--out")
    if target.is_dir():  # the staged folder is made, and renamed, beside it
        parent = target.parent if str(target.parent) else Path(".")
        check_writable_folder(parent, what=f"--out {target}")
    if target.is_dir() and any(target.iterdir()) and not overwrite \
            and not _made_by(target, command):
        raise OutputPathError(
            f"--out {target} is a non-empty folder that surface-finish {command} did not make "
            f"(no {OUTPUT_MARKER} in it); choose a new or empty folder, or pass --overwrite to "
            "replace its files of the same names")
    return target


@contextlib.contextmanager
def staged_output_folder(path: str | Path, command: str,
                         overwrite: bool = False) -> Iterator[Path]:
    """A temporary folder beside ``path`` to write the outputs into; when the block ends
    without an exception its files replace ``path``'s (module docstring), and on any
    exception (Ctrl-C included) it is removed and ``path`` is untouched."""
    target = check_output_folder(path, command, overwrite)
    parent = target.parent if str(target.parent) else Path(".")
    stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=parent))
    try:
        yield stage
        foreign = target.is_dir() and any(target.iterdir()) and not _made_by(target, command)
        if not foreign:
            (stage / OUTPUT_MARKER).write_text(f"surface-finish {command}\n")
        with _sigint_deferred():  # the moves take milliseconds: not cut halfway by Ctrl-C
            _publish(stage, target, foreign)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _publish(stage: Path, target: Path, foreign: bool) -> None:
    if not target.exists():
        os.replace(stage, target)
        return
    if not foreign:  # empty, or the command's own earlier output: swap the folders
        backup = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        os.replace(target, backup / "out")
        os.replace(stage, target)
        shutil.rmtree(backup, ignore_errors=True)
        return
    for item in stage.iterdir():  # --overwrite on a user's folder: same names only
        destination = target / item.name
        if destination.is_dir() and not destination.is_symlink():
            shutil.rmtree(destination)
        os.replace(item, destination)


def _made_by(folder: Path, command: str) -> bool:
    marker = folder / OUTPUT_MARKER
    try:
        return marker.is_file() and marker.read_text().strip() == f"surface-finish {command}"
    except OSError:
        return False


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[None]:
    """Hold SIGINT back for the block (delivered when it ends)."""
    try:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    except (AttributeError, OSError, ValueError):  # a platform without it
        yield
        return
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
