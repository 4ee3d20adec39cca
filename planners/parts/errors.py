"""Errors raised while turning a part's source (a file, a name) into a finishable workpiece.

Every error is a ``WorkpieceError`` (a ``ValueError``) whose message starts with the source it
is about (the file's path, the part's name) and says what is wrong; ``source`` and ``problem``
hold the two parts. All are raised before any simulation or solve.
"""

from __future__ import annotations

from pathlib import Path


class WorkpieceError(ValueError):
    """A part's source cannot be made into a workpiece; the message names the source."""

    def __init__(self, source: str | Path, problem: str) -> None:
        self.source = str(source)
        self.problem = problem
        super().__init__(f"{self.source}: {problem}")


class UnknownPartError(WorkpieceError):
    """A name that is neither a built-in part nor an existing file."""


class WorkpieceFileNotFoundError(WorkpieceError):
    """The part's file does not exist (or is not a regular file)."""


class UnsupportedFormatError(WorkpieceError):
    """The file's suffix is not one of the supported mesh, scan or height-grid formats."""


class EmptyWorkpieceFileError(WorkpieceError):
    """The file is empty, or holds no faces, points or heights."""


class UnreadableWorkpieceFileError(WorkpieceError):
    """The file cannot be parsed as the format its suffix names."""


class GridFormatError(WorkpieceError):
    """A height grid's arrays have the wrong keys, shapes or spacing (or a .npy grid has no
    ``grid_spacing_m``)."""


class NonFiniteDataError(WorkpieceError):
    """Points, vertices or grid axes hold NaN or infinite values."""


class ImplausibleSizeError(WorkpieceError):
    """The part's extent is implausible for a finished part: a file in millimetres read as
    metres, or the reverse."""


class ApproachDirectionError(WorkpieceError):
    """The approach direction is not a finite non-zero 3-vector, or cannot apply to the source
    (a height grid or built-in part is finished from its own +z)."""


class NonManifoldMeshError(WorkpieceError):
    """A mesh has edges shared by more than two faces, or is meant as a closed solid but is not
    watertight or consistently wound."""


class NotAHeightFunctionError(WorkpieceError):
    """The side seen from the approach direction has steep walls, steps or overhangs inside its
    region (or a scan has several layers), so it is no usable height function."""


class NoVisibleSurfaceError(WorkpieceError):
    """Nothing of the part, or nothing flatter than the slope limit, is seen from the approach
    direction."""


class SparseDataError(WorkpieceError):
    """A scan has too few points, too coarse a spacing, or a hole wider than the fill limit to
    cover its region."""


class OutOfReachError(WorkpieceError):
    """A point of the placed part lies beyond the robot's reach."""
