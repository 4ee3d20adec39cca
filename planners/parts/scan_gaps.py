"""What of a scanned surface was measured and what was filled in: the scan's gaps.

A scan leaves gaps inside its region where the scanner saw nothing (an occluded spot, a
shiny patch). ``scan_surface`` fills each enclosed gap up to ``ScanCleaning.max_hole_m``
across with the minimum-curvature fill (``grid_fill``) so the surface stays C², and keeps it
in the footprint. ``GappedSplineSurface`` is that surface with the gaps it filled
(``ScanGap``: centre, size and nodes on the surface's own node grid), so a program can decide
per gap whether to finish over it (a spot smaller than the pad's contact spot: the scanner
missed a bit of a continuous surface) or to treat it as a hole of the part
(``planners.programs.raster``: ``RasterPattern.gap_size_m``, ``fill_gaps``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planners.parts.footprint import Hole
from planners.parts.spline_surface import SplineSurface
from planners.parts.surface import HeightSurface


@dataclass(frozen=True, eq=False)
class ScanGap:
    """A gap of a scan that the surface fills: its centre (x, y) [m] in the surface frame, the
    diameter of the largest disc inside it [m], and its (ny, nx) mask on the surface's node
    grid (``SplineSurface.x_m``, ``y_m``, padding included)."""

    centre_m: tuple[float, float]
    diameter_m: float
    nodes: np.ndarray = field(repr=False)


@dataclass(frozen=True, eq=False)
class GappedSplineSurface(SplineSurface):
    """A ``SplineSurface`` that knows which of its footprint was filled in rather than
    measured: ``gaps`` (module docstring). Everything else is the spline surface's."""

    gaps: tuple[ScanGap, ...] = ()


def with_gaps(surface: SplineSurface, holes: list[Hole], pad_cells: int) -> GappedSplineSurface:
    """``surface`` (made by ``SplineSurface.from_samples`` with ``pad_cells`` of padding) as a
    ``GappedSplineSurface`` whose gaps are ``holes`` (masks on the unpadded grid)."""
    gaps = tuple(ScanGap(hole.centre_m, hole.diameter_m,
                         np.pad(hole.nodes, pad_cells, constant_values=False))
                 for hole in holes)
    out = GappedSplineSurface.__new__(GappedSplineSurface)
    for key, value in surface.__dict__.items():  # the fitted spline as is: no second fit
        object.__setattr__(out, key, value)
    object.__setattr__(out, "gaps", gaps)
    return out


def filled_gaps(surface: HeightSurface) -> tuple[ScanGap, ...]:
    """The gaps ``surface`` fills (none for a surface that was measured everywhere or is a
    closed form)."""
    return tuple(getattr(surface, "gaps", ()))
