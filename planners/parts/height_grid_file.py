"""Height grids from files: ``.npz`` with its axes, or ``.npy`` with an explicit spacing.

File conventions (lengths in the file's ``units``, metres by default):

- ``.npz`` with arrays ``z`` (ny, nx), ``x`` (nx,), ``y`` (ny,): z[i, j] is the height at
  (x[j], y[i]) in the part frame (rows along y, as a MuJoCo heightfield or ``np.meshgrid``);
  x and y strictly increasing and evenly spaced.
- ``.npy`` with a 2-D array z (ny, nx) (neither side 3: an (N, 3) array is a point cloud):
  square cells of ``grid_spacing_m`` [m] (required), the grid centred on the part origin,
  x[j] = (j − (nx − 1)/2)·spacing, y[i] = (i − (ny − 1)/2)·spacing.

NaN heights mark nodes without data: the footprint is the nodes with data, and enclosed NaN
regions narrower than ``max_hole_m`` are filled (wider ones stay holes of the part). Heights
are along the part's +z, so a grid is finished from +z; the spline interpolates the samples.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planners.parts.approach import is_default_approach
from planners.parts.errors import (
    ApproachDirectionError,
    EmptyWorkpieceFileError,
    GridFormatError,
    NonFiniteDataError,
    UnreadableWorkpieceFileError,
)
from planners.parts.footprint import enclosed_holes, grid_spacing
from planners.parts.loaded_surface import LoadedSurface
from planners.parts.source_file import existing_file
from planners.parts.spline_surface import SplineSurface
from planners.parts.units import check_plausible_extent, unit_scale

MAX_FILL_HOLE_M = 0.03
"""Widest hole [m] (diameter of the largest disc inside it) filled in a grid or scan."""


def read_npy(path: Path) -> np.ndarray:
    """The array in a ``.npy`` file (no pickles); ``UnreadableWorkpieceFileError`` if none."""
    try:
        return np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as error:
        raise UnreadableWorkpieceFileError(path, f"not a readable .npy array ({error})") from error


def _grid_axes_npy(path: Path, z: np.ndarray, grid_spacing_m: float | None,
                   scale: float) -> tuple[np.ndarray, np.ndarray]:
    if grid_spacing_m is None:
        raise GridFormatError(path, "a .npy height grid needs grid_spacing_m (square cells, "
                                    "centred on the part origin); use a .npz with x, y and z "
                                    "arrays for any other axes")
    spacing = float(grid_spacing_m)
    if not (np.isfinite(spacing) and spacing > 0.0):
        raise GridFormatError(path, f"grid_spacing_m must be positive, got {grid_spacing_m!r}")
    ny, nx = z.shape
    return ((np.arange(nx) - 0.5 * (nx - 1)) * spacing / scale,
            (np.arange(ny) - 0.5 * (ny - 1)) * spacing / scale)


def read_height_grid(path: str | Path, *, units: str = "m", grid_spacing_m: float | None = None,
                     array: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x (nx,), y (ny,), z (ny, nx)) [m] of a height-grid file (module docstring), NaN where
    there is no data. ``array``: the ``.npy`` content when the caller has read it already."""
    path = existing_file(path)
    scale = unit_scale(units, path)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as archive:
                arrays = {key: np.asarray(archive[key]) for key in archive.files}
        except (ValueError, OSError, EOFError, KeyError) as error:
            raise UnreadableWorkpieceFileError(path, f"not a readable .npz archive ({error})") \
                from error
        missing = [key for key in ("x", "y", "z") if key not in arrays]
        if missing:
            raise GridFormatError(path, f"a .npz height grid needs arrays x, y and z; missing "
                                        f"{missing}, found {sorted(arrays)}")
        x, y, z = arrays["x"], arrays["y"], arrays["z"]
    elif suffix == ".npy":
        z = read_npy(path) if array is None else np.asarray(array)
        x = y = None
    else:
        raise GridFormatError(path, f"a height grid is a .npz or .npy file, got {suffix!r}")
    for name, value in (("x", x), ("y", y), ("z", z)):
        if value is not None and not np.issubdtype(np.asarray(value).dtype, np.number):
            raise GridFormatError(path, f"array {name} must be numeric, got dtype "
                                        f"{np.asarray(value).dtype}")
    z = np.asarray(z, dtype=float)
    if z.ndim != 2 or min(z.shape) < 4:
        raise GridFormatError(path, f"heights must be a 2-D array with >= 4 nodes a side, got "
                                    f"shape {z.shape}")
    if x is None:
        x, y = _grid_axes_npy(path, z, grid_spacing_m, scale)
    x = np.asarray(x, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float).reshape(-1)
    if z.shape != (y.size, x.size):
        raise GridFormatError(path, f"z must have shape (len(y), len(x)) = {(y.size, x.size)}, "
                                    f"got {z.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))) or np.isinf(z).any():
        raise NonFiniteDataError(path, "the grid's axes or heights hold infinite or NaN values "
                                       "(NaN heights mark missing data; axes must be finite)")
    try:
        grid_spacing(x, y)
    except ValueError as error:
        raise GridFormatError(path, str(error)) from error
    if not np.isfinite(z).any():
        raise EmptyWorkpieceFileError(path, "the height grid has no finite height")
    return x * scale, y * scale, z * scale


def load_height_grid(path: str | Path, *, units: str = "m",
                     approach: tuple[float, float, float] = (0.0, 0.0, 1.0),
                     grid_spacing_m: float | None = None, max_hole_m: float = MAX_FILL_HOLE_M,
                     array: np.ndarray | None = None) -> LoadedSurface:
    """The part of a height-grid file as a ``SplineSurface`` through its samples (module
    docstring); the surface frame is the part frame."""
    path = Path(path)
    if not is_default_approach(approach):
        raise ApproachDirectionError(path, f"a height grid is finished from its own +z, got "
                                           f"approach {tuple(approach)}; rotate the part with "
                                           "its placement instead")
    x, y, z = read_height_grid(path, units=units, grid_spacing_m=grid_spacing_m, array=array)
    data = np.isfinite(z)
    X, Y = np.meshgrid(x, y)
    check_plausible_extent(np.stack([X[data], Y[data], z[data]], axis=-1), units, path)
    footprint = data.copy()
    filled = 0
    for hole in enclosed_holes(data, x, y):
        if hole.diameter_m <= max_hole_m:
            footprint |= hole.nodes
            filled += 1
    surface = SplineSurface.from_samples(x, y, z, footprint, name=str(path))
    return LoadedSurface(surface, np.eye(3), str(path), "height grid",
                         {"nodes": float(data.sum()), "spacing_m": float(x[1] - x[0]),
                          "holes_filled": float(filled)})
