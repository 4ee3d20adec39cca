"""A point-cloud scan made into a smooth surface: strays removed, noise smoothed, holes filled.

In the surface frame (z along the approach direction), ``ScanCleaning``'s steps:

1. Stray returns, statistically (a k-d tree, scipy's ``cKDTree``): a point whose mean
   distance to its ``neighbours`` nearest points exceeds the scan's median by more than
   ``stray_mads`` robust deviations (1.4826 MAD) is dropped. Then, against a first local fit,
   a point farther than ``residual_sigmas`` robust deviations of the residuals from it (a
   stray near the surface), or where too few points surround it to judge, is dropped too.
2. Gridding: the points are binned on nodes ``cell_m`` apart; each bin's mean height is
   carried to its node along the first fit's slope (no sub-cell error).
3. Smoothing: local quadratic regression with a Gaussian window of ``kernel_sigma_m``
   (``local_fit``): unbiased on curved parts; for σ = 0.2 mm noise at 1 point/mm² it leaves
   ~0.02 mm of height noise and ~0.1° of normal noise.
4. Footprint and holes: the nodes where the window's point count is at least
   ``support_fraction`` of the scan's typical (1/2: the edge of the data) form the region;
   holes in it up to ``max_hole_m`` across are filled (minimum-curvature fill), a wider one
   means the scan does not cover its region (``SparseDataError``), as does a median point
   spacing above ``max_point_spacing_m`` or fewer than ``min_points`` points. The surface
   remembers the gaps it filled (``scan_gaps.GappedSplineSurface``): the raster finishes over
   the small ones and treats the others as holes (``RasterPattern.gap_size_m``, ``fill_gaps``).

More than ``max_rejected_fraction`` of the points off the fitted surface means several layers
(a scan from all sides): ``NotAHeightFunctionError``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.ndimage as ndi
from scipy.spatial import cKDTree

from planners.parts.approach import approach_rotation
from planners.parts.errors import NotAHeightFunctionError, SparseDataError
from planners.parts.footprint import enclosed_holes
from planners.parts.height_grid_file import MAX_FILL_HOLE_M
from planners.parts.loaded_surface import LoadedSurface
from planners.parts.local_fit import LocalFit, local_quadratic_fit
from planners.parts.scan_file import read_points
from planners.parts.scan_gaps import with_gaps
from planners.parts.spline_surface import PAD_CELLS, SplineSurface
from planners.parts.units import check_plausible_extent

_MAD_TO_SIGMA = 1.4826  # robust standard deviation per median absolute deviation (Gaussian)


@dataclass(frozen=True)
class ScanCleaning:
    """Parameters of a scan's cleaning and smoothing (module docstring) [m where named _m]."""

    neighbours: int = 8
    stray_mads: float = 6.0
    residual_sigmas: float = 4.0
    cell_m: float = 2e-3
    kernel_sigma_m: float = 8e-3
    support_fraction: float = 0.5
    max_hole_m: float = MAX_FILL_HOLE_M
    max_point_spacing_m: float = 2.5e-3
    min_points: int = 200
    max_rejected_fraction: float = 0.2

    def __post_init__(self) -> None:
        if self.neighbours < 2:
            raise ValueError(f"ScanCleaning.neighbours must be >= 2, got {self.neighbours}")
        for name in ("stray_mads", "residual_sigmas", "cell_m", "kernel_sigma_m", "max_hole_m",
                     "max_point_spacing_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"ScanCleaning.{name} must be positive, got {value}")
        if not 0.0 < self.support_fraction < 1.0:
            raise ValueError("ScanCleaning.support_fraction must lie in (0, 1)")
        if not 0.0 < self.max_rejected_fraction < 1.0:
            raise ValueError("ScanCleaning.max_rejected_fraction must lie in (0, 1)")
        if self.min_points < 16:
            raise ValueError("ScanCleaning.min_points must be >= 16")


@dataclass(frozen=True, eq=False)
class _Bins:
    counts: np.ndarray  # (ny, nx)
    mean_z: np.ndarray  # (ny, nx), 0 where empty
    mean_dx: np.ndarray  # mean offset of the bin's points from its node [m]
    mean_dy: np.ndarray
    index: np.ndarray  # (N,) flat node index per point


def _bin(points: np.ndarray, x: np.ndarray, y: np.ndarray) -> _Bins:
    dx, dy = x[1] - x[0], y[1] - y[0]
    ix = np.clip(np.rint((points[:, 0] - x[0]) / dx).astype(np.int64), 0, x.size - 1)
    iy = np.clip(np.rint((points[:, 1] - y[0]) / dy).astype(np.int64), 0, y.size - 1)
    index = iy * x.size + ix
    size = x.size * y.size
    counts = np.bincount(index, minlength=size).astype(float)
    safe = np.maximum(counts, 1.0)

    def mean(values: np.ndarray) -> np.ndarray:
        return (np.bincount(index, weights=values, minlength=size) / safe).reshape(y.size, x.size)

    return _Bins(counts.reshape(y.size, x.size), mean(points[:, 2]), mean(points[:, 0] - x[ix]),
                 mean(points[:, 1] - y[iy]), index)


def _residuals(points: np.ndarray, bins: _Bins, fit: LocalFit, x: np.ndarray,
               y: np.ndarray) -> np.ndarray:
    """Height of each point above the fit at its node, carried along the fit's slope (NaN
    where the fit is not valid)."""
    iy, ix = np.divmod(bins.index, x.size)
    model = (fit.height[iy, ix] + fit.slope_x[iy, ix] * (points[:, 0] - x[ix])
             + fit.slope_y[iy, ix] * (points[:, 1] - y[iy]))
    return points[:, 2] - model


def _robust_sigma(values: np.ndarray) -> float:
    values = values[np.isfinite(values)]
    return _MAD_TO_SIGMA * float(np.median(np.abs(values - np.median(values))))


def scan_heights(points_surface_m: np.ndarray, source: str | Path,
                 cleaning: ScanCleaning = ScanCleaning()  # noqa: B008
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, float]]:
    """(x (nx,), y (ny,), heights (ny, nx) NaN without data, footprint (ny, nx), diagnostics)
    of scan points (N, 3) [m] in the surface frame (module docstring)."""
    pts = np.asarray(points_surface_m, dtype=float)
    total = len(pts)
    if total < cleaning.min_points:
        raise SparseDataError(source, f"the scan has {total} points, fewer than "
                                      f"{cleaning.min_points}")
    # 1a. Stray returns by their distance to their neighbours.
    distances, _ = cKDTree(pts).query(pts, k=cleaning.neighbours + 1)
    mean_distance = distances[:, 1:].mean(axis=1)
    median = float(np.median(mean_distance))
    spread = max(_MAD_TO_SIGMA * float(np.median(np.abs(mean_distance - median))), 0.05 * median)
    keep = mean_distance <= median + cleaning.stray_mads * spread
    spacing = float(np.median(distances[keep, 1]))
    if spacing > cleaning.max_point_spacing_m:
        raise SparseDataError(source, f"the scan's median point spacing is {spacing * 1e3:.2f} "
                                      f"mm, coarser than {cleaning.max_point_spacing_m * 1e3:g} "
                                      "mm: too sparse to fit the surface")
    pts_sor = pts[keep]

    # 2. Nodes over the points' footprint, a cell apart.
    lo, hi = pts_sor[:, :2].min(axis=0), pts_sor[:, :2].max(axis=0)
    n = np.maximum(np.ceil((hi - lo) / cleaning.cell_m).astype(int) + 1, 8)
    centre = 0.5 * (lo + hi)
    x, y = (centre[k] + cleaning.cell_m * (np.arange(n[k]) - 0.5 * (n[k] - 1)) for k in (0, 1))
    spacing_xy = (cleaning.cell_m, cleaning.cell_m)
    sigma_cells = cleaning.kernel_sigma_m / cleaning.cell_m

    # 1b + 3. First fit, strays near the surface by their residual, second fit.
    bins = _bin(pts_sor, x, y)
    first = local_quadratic_fit(bins.counts, bins.mean_z, spacing_xy, sigma_cells)
    residual = _residuals(pts_sor, bins, first, x, y)
    sigma = _robust_sigma(residual)
    # Points where the first fit is not valid (too few neighbours to judge them) go too.
    inlier = np.abs(residual) <= cleaning.residual_sigmas * max(sigma, 1e-7)
    rejected = total - int(inlier.sum())
    if rejected > cleaning.max_rejected_fraction * total:
        raise NotAHeightFunctionError(
            source, f"{rejected} of {total} points lie off a single height function seen from "
                    "the approach direction (several layers, or a scan from all sides)")
    pts_clean = pts_sor[inlier]
    bins = _bin(pts_clean, x, y)
    slope_x = np.where(first.valid, first.slope_x, 0.0)
    slope_y = np.where(first.valid, first.slope_y, 0.0)
    at_node = bins.mean_z - slope_x * bins.mean_dx - slope_y * bins.mean_dy
    fit = local_quadratic_fit(bins.counts, at_node, spacing_xy, sigma_cells)
    noise = _robust_sigma(_residuals(pts_clean, bins, fit, x, y))

    # 4. Region where the data are, its holes, and the heights.
    typical = float(np.median(fit.support[bins.counts > 0]))
    data = fit.valid & (fit.support >= cleaning.support_fraction * typical)
    labels, count = ndi.label(data)
    if count > 1:
        data = labels == (int(np.argmax(np.bincount(labels.ravel())[1:])) + 1)
    footprint = data.copy()
    holes = enclosed_holes(data, x, y)
    for hole in holes:
        if hole.diameter_m > cleaning.max_hole_m:
            cx, cy = hole.centre_m
            raise SparseDataError(
                source, f"the scan has a hole {hole.diameter_m * 1e3:.0f} mm across around "
                        f"surface-frame (x, y) = ({cx:.4f}, {cy:.4f}) m, wider than the "
                        f"{cleaning.max_hole_m * 1e3:.0f} mm the fill may bridge")
        footprint |= hole.nodes
    diagnostics = {"points": float(total), "strays_by_distance": float(total - len(pts_sor)),
                   "strays_by_residual": float(len(pts_sor) - len(pts_clean)),
                   "point_spacing_m": spacing, "noise_m": noise, "holes_filled": float(len(holes)),
                   "cell_m": cleaning.cell_m}
    return x, y, np.where(data, fit.height, np.nan), footprint, diagnostics


def load_scan_surface(path: str | Path, *, units: str = "m",
                      approach: tuple[float, float, float] = (0.0, 0.0, 1.0),
                      cleaning: ScanCleaning = ScanCleaning(),  # noqa: B008
                      array: np.ndarray | None = None) -> LoadedSurface:
    """The surface of a scan file (``scan_file``) seen from ``approach`` (part frame), cleaned
    and smoothed (module docstring), as a ``SplineSurface`` in the surface frame
    ``approach_rotation(approach)`` that lists the gaps it filled (a ``GappedSplineSurface``;
    ``diagnostics["largest_gap_m"]``: the widest one's size, 0 without). ``array``: the points
    when the caller has read them."""
    path = Path(path)
    R_part_surface = approach_rotation(approach, path)
    points = read_points(path, units=units, array=array)
    check_plausible_extent(points, units, path)
    x, y, z, footprint, diagnostics = scan_heights(points @ R_part_surface, path, cleaning)
    surface = SplineSurface.from_samples(x, y, z, footprint, pad_cells=PAD_CELLS, name=str(path))
    gaps = enclosed_holes(np.isfinite(z), x, y)
    surface = with_gaps(surface, gaps, PAD_CELLS)
    diagnostics["largest_gap_m"] = max((gap.diameter_m for gap in gaps), default=0.0)
    return LoadedSurface(surface, R_part_surface, str(path), "scan", diagnostics)

