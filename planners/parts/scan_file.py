"""Point-cloud scans from files: N x 3 points (x, y, z) in the part frame.

Formats: ``.xyz`` (whitespace-separated columns), ``.csv`` (comma-separated, one optional
header line), the first three columns x, y, z and any further ones (normals, intensity)
ignored; ``.ply`` without faces (read with trimesh); ``.npy`` with an (N, 3) array. Lengths in
the file's ``units``. A NaN or infinite coordinate is refused by name.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planners.parts.errors import (
    EmptyWorkpieceFileError,
    NonFiniteDataError,
    UnreadableWorkpieceFileError,
    UnsupportedFormatError,
)
from planners.parts.source_file import existing_file
from planners.parts.units import unit_scale

SCAN_SUFFIXES = (".xyz", ".csv", ".ply", ".npy")
"""File suffixes read as point clouds (a .ply with faces is a mesh, a 2-D .npy other than
(N, 3) a height grid)."""


def _read_text(path: Path, delimiter: str | None) -> np.ndarray:
    with path.open("r", encoding="utf-8", errors="replace") as stream:
        first = stream.readline()
    fields = [f for f in (first.split(delimiter) if delimiter else first.split()) if f.strip()]
    try:
        [float(f) for f in fields[:3]]
        header = 0
    except ValueError:
        header = 1  # a line of column names
    try:
        points = np.loadtxt(path, delimiter=delimiter, usecols=(0, 1, 2), skiprows=header,
                            comments="#", ndmin=2, dtype=float)
    except (ValueError, IndexError) as error:
        raise UnreadableWorkpieceFileError(
            path, f"cannot parse as {path.suffix[1:]} points: x y z columns expected "
                  f"({error})") from error
    return points


def read_points(path: str | Path, *, units: str = "m",
                array: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) points [m] of a scan file (module docstring). ``array``: the ``.npy`` content
    (or a .ply's vertices) when the caller has read it already."""
    path = existing_file(path)
    scale = unit_scale(units, path)
    suffix = path.suffix.lower()
    if array is not None:
        points = np.asarray(array)
    elif suffix == ".xyz":
        points = _read_text(path, None)
    elif suffix == ".csv":
        points = _read_text(path, ",")
    elif suffix == ".npy":
        try:
            points = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as error:
            raise UnreadableWorkpieceFileError(path, f"not a readable .npy array ({error})") \
                from error
    elif suffix == ".ply":
        from planners.parts.mesh_file import read_geometry

        geometry = read_geometry(path)
        if hasattr(geometry, "faces"):
            raise UnsupportedFormatError(path, "the .ply file has faces: it is a mesh, not a "
                                               "point cloud")
        points = np.asarray(geometry.vertices)
    else:
        raise UnsupportedFormatError(path, f"not a scan file; scan suffixes: {SCAN_SUFFIXES}")
    if not np.issubdtype(points.dtype, np.number) or points.ndim != 2 or points.shape[1] != 3:
        raise UnreadableWorkpieceFileError(path, f"a scan is an (N, 3) array of x, y, z, got "
                                                 f"shape {points.shape} of {points.dtype}")
    points = np.asarray(points, dtype=float)
    if len(points) == 0:
        raise EmptyWorkpieceFileError(path, "the scan holds no point")
    finite = np.isfinite(points).all(axis=1)
    if not finite.all():
        first = int(np.flatnonzero(~finite)[0])
        raise NonFiniteDataError(path, f"{int((~finite).sum())} of {len(points)} points are "
                                       f"NaN or infinite (the first is point {first})")
    return points * scale
