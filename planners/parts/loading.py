"""One entry point from any part source to a placed ``Workpiece``.

A source is a built-in part's name (``BUILTIN_PARTS``), a file, or a ``Workpiece`` (returned
as is). The file's suffix picks the loader: ``.stl``/``.obj`` a mesh (``mesh_file``), ``.ply`` a
mesh if it has faces and a point cloud if not (``scan_surface``), ``.xyz``/``.csv`` a point
cloud, ``.npy`` a point cloud if (N, 3) and a height grid otherwise, ``.npz`` a height grid
(``height_grid_file``). Every problem with the source's file or name is a named
``WorkpieceError`` raised here, before any simulation or solve; a call that cannot apply
(units with a built-in part, a placement with a ``Workpiece``, a source of another type) is a
plain ``ValueError``/``TypeError``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planners.parts.approach import DEFAULT_APPROACH, approach_rotation, is_default_approach
from planners.parts.catalog import BUILTIN_PARTS, builtin_surface, default_placement
from planners.parts.errors import (
    ApproachDirectionError,
    UnknownPartError,
    UnsupportedFormatError,
)
from planners.parts.height_grid_file import load_height_grid, read_npy
from planners.parts.loaded_surface import LoadedSurface
from planners.parts.mesh_file import load_mesh_surface, read_geometry
from planners.parts.reach import check_robot_reach
from planners.parts.scan_surface import load_scan_surface
from planners.parts.source_file import existing_file
from planners.parts.units import unit_scale
from planners.parts.workpiece import Workpiece, placement_pose

SUPPORTED_SUFFIXES = (".stl", ".obj", ".ply", ".xyz", ".csv", ".npy", ".npz")
"""Part file suffixes ``load_surface`` reads (module docstring)."""


def load_surface(source: str | Path, *, units: str = "m",
                 approach: tuple[float, float, float] = DEFAULT_APPROACH,
                 grid_spacing_m: float | None = None) -> LoadedSurface:
    """The surface model of a built-in part or a part file (module docstring), in its surface
    frame (z along ``approach``, a direction in the part frame; ``approach_rotation``).
    ``units``: the file's length unit ("m" or "mm"); ``grid_spacing_m``: the square cell [m]
    of a ``.npy`` height grid."""
    if isinstance(source, str) and source in BUILTIN_PARTS:
        if not is_default_approach(approach):
            raise ApproachDirectionError(source, "a built-in part is finished from its own +z; "
                                                 "rotate it with its placement instead")
        unit_scale(units, source)
        if units != "m":
            raise ValueError(f"{source}: units apply to part files, not to built-in parts")
        return LoadedSurface(builtin_surface(source), np.eye(3), source, "built-in")
    if not isinstance(source, (str, Path)):
        raise TypeError(f"a part source is a built-in name, a file path or a Workpiece, got "
                        f"{type(source).__name__}")
    path = Path(source)
    suffix = path.suffix.lower()
    if not suffix and not path.exists():
        raise UnknownPartError(path, f"neither a built-in part ({', '.join(sorted(BUILTIN_PARTS))})"
                                     " nor an existing file")
    path = existing_file(path)
    unit_scale(units, path)
    approach_rotation(approach, path)  # a bad approach is named before any parsing
    if suffix in (".stl", ".obj"):
        return load_mesh_surface(path, units=units, approach=approach)
    if suffix == ".ply":
        geometry = read_geometry(path)
        if hasattr(geometry, "faces"):
            return load_mesh_surface(path, units=units, approach=approach, geometry=geometry)
        return load_scan_surface(path, units=units, approach=approach,
                                 array=np.asarray(geometry.vertices))
    if suffix in (".xyz", ".csv"):
        return load_scan_surface(path, units=units, approach=approach)
    if suffix == ".npy":
        array = read_npy(path)
        if array.ndim == 2 and array.shape[1] == 3:
            return load_scan_surface(path, units=units, approach=approach, array=array)
        return load_height_grid(path, units=units, approach=approach,
                                grid_spacing_m=grid_spacing_m, array=array)
    if suffix == ".npz":
        return load_height_grid(path, units=units, approach=approach)
    raise UnsupportedFormatError(path, f"unsupported part file suffix {suffix!r}; supported: "
                                       f"{', '.join(SUPPORTED_SUFFIXES)} or a built-in name "
                                       f"({', '.join(sorted(BUILTIN_PARTS))})")


def load_workpiece(source: str | Path | Workpiece,
                   placement: tuple[float, ...] | np.ndarray | None = None, *,
                   units: str = "m", approach: tuple[float, float, float] = DEFAULT_APPROACH,
                   robot_name: str = "ur10", grid_spacing_m: float | None = None) -> Workpiece:
    """The part ``source`` (module docstring) placed in the robot's base frame.

    ``placement``: where the *part frame* sits, (x, y, z) [m] or (x, y, z, rx, ry, rz)
    [m, rad] as ``placement_pose`` reads it; None: ``default_placement(robot_name)``. The
    workpiece's surface frame is then R_world_surface = R_world_part @ R_part_surface at the
    part's origin. A ``Workpiece`` is returned as is (it is placed already: passing a
    placement, units or approach with it is an error). The placed part must lie within the
    robot's reach (``check_robot_reach``): ``OutOfReachError`` if not.
    """
    if isinstance(source, Workpiece):
        if placement is not None or units != "m" or not is_default_approach(approach) \
                or grid_spacing_m is not None:
            raise ValueError(f"{source.name}: a Workpiece is placed already; pass no placement, "
                             "units, approach or grid spacing with it")
        check_robot_reach(source, robot_name)
        return source
    loaded = load_surface(source, units=units, approach=approach, grid_spacing_m=grid_spacing_m)
    p_world_part, R_world_part = placement_pose(
        default_placement(robot_name) if placement is None else placement)
    name = source if isinstance(source, str) and source in BUILTIN_PARTS else Path(source).name
    workpiece = Workpiece(loaded.surface, p_world_part, R_world_part @ loaded.R_part_surface,
                          name)
    check_robot_reach(workpiece, robot_name)
    return workpiece
