"""Parts: surface models of what is finished, and their placement in the robot's world.

A part's finishing side is a ``HeightSurface`` (z = h(x, y) in its surface frame, z along the
approach direction); a ``Workpiece`` places it in the robot base frame and answers closest-point
queries. Built-in parts are closed forms (blade, saddle, dome, cylinder); ``load_workpiece``
also makes one from a mesh, a point-cloud scan or a height grid (a ``SplineSurface``), every bad
input a named ``WorkpieceError``. No simulator here: the env builds its collision geometry from
the same surface.
"""

from planners.parts.approach import DEFAULT_APPROACH, approach_rotation
from planners.parts.blade import BladeGeometry
from planners.parts.catalog import (
    BUILTIN_PARTS,
    DEFAULT_PART,
    DEFAULT_PLACEMENT_M,
    builtin_surface,
    default_placement,
    default_workpiece,
)
from planners.parts.cylinder import CylinderSection
from planners.parts.dome import DomeCap
from planners.parts.errors import (
    ApproachDirectionError,
    EmptyWorkpieceFileError,
    GridFormatError,
    ImplausibleSizeError,
    NonFiniteDataError,
    NonManifoldMeshError,
    NotAHeightFunctionError,
    NoVisibleSurfaceError,
    OutOfReachError,
    SparseDataError,
    UnknownPartError,
    UnreadableWorkpieceFileError,
    UnsupportedFormatError,
    WorkpieceError,
    WorkpieceFileNotFoundError,
)
from planners.parts.height_grid_file import load_height_grid
from planners.parts.loaded_surface import LoadedSurface
from planners.parts.loading import SUPPORTED_SUFFIXES, load_surface, load_workpiece
from planners.parts.mesh_file import load_mesh_surface
from planners.parts.reach import ROBOT_REACH_M, check_reach, check_robot_reach
from planners.parts.saddle import SaddlePanel
from planners.parts.scan_surface import ScanCleaning, load_scan_surface
from planners.parts.spline_surface import SplineSurface
from planners.parts.surface import HeightSurface
from planners.parts.visible_side import MeshSampling
from planners.parts.workpiece import SurfaceProjection, Workpiece, placement_pose

__all__ = [
    "BUILTIN_PARTS",
    "DEFAULT_APPROACH",
    "DEFAULT_PART",
    "DEFAULT_PLACEMENT_M",
    "ROBOT_REACH_M",
    "SUPPORTED_SUFFIXES",
    "ApproachDirectionError",
    "BladeGeometry",
    "CylinderSection",
    "DomeCap",
    "EmptyWorkpieceFileError",
    "GridFormatError",
    "HeightSurface",
    "ImplausibleSizeError",
    "LoadedSurface",
    "MeshSampling",
    "NoVisibleSurfaceError",
    "NonFiniteDataError",
    "NonManifoldMeshError",
    "NotAHeightFunctionError",
    "OutOfReachError",
    "SaddlePanel",
    "ScanCleaning",
    "SparseDataError",
    "SplineSurface",
    "SurfaceProjection",
    "UnknownPartError",
    "UnreadableWorkpieceFileError",
    "UnsupportedFormatError",
    "Workpiece",
    "WorkpieceError",
    "WorkpieceFileNotFoundError",
    "approach_rotation",
    "builtin_surface",
    "check_reach",
    "check_robot_reach",
    "default_placement",
    "default_workpiece",
    "load_height_grid",
    "load_mesh_surface",
    "load_scan_surface",
    "load_surface",
    "load_workpiece",
    "placement_pose",
]
