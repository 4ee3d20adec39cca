"""Checks every part file passes before it is parsed: it exists, is a file, is not empty."""

from __future__ import annotations

from pathlib import Path

from planners.parts.errors import EmptyWorkpieceFileError, WorkpieceFileNotFoundError


def existing_file(path: str | Path) -> Path:
    """``path`` as a ``Path``; ``WorkpieceFileNotFoundError`` if it is not an existing regular
    file, ``EmptyWorkpieceFileError`` if it has no bytes."""
    path = Path(path)
    if not path.is_file():
        what = "is not a regular file" if path.exists() else "does not exist"
        raise WorkpieceFileNotFoundError(path, f"the part file {what}")
    if path.stat().st_size == 0:
        raise EmptyWorkpieceFileError(path, "the part file is empty")
    return path
