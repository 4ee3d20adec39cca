"""Heights for the grid nodes a source has no data at: the minimum-curvature fill.

The unknown heights minimize the discrete thin-plate energy Σ (z_xx² + 2 z_xy² + z_yy²) over
the grid (second differences, natural at the grid's border) with the known heights fixed, the
classic minimum-curvature gridding (Briggs 1974). Quadratic surfaces have constant second
differences and are reproduced exactly in holes; beyond the data the fill continues almost
linearly. A cubic spline through the filled grid is then C² everywhere, and the surface stays
finite and smooth past the footprint's edge.

The solve covers every unknown node when there are at most ``FILL_ALL_MAX_NODES`` of them
(about a second on two cores): the grid is then C² to its border, and closest-point Newton
iterations from points well off the part see a smooth surface. On larger grids it covers the
holes and the unknown nodes within ``FILL_BAND_CELLS`` of the data; nodes farther out take the
height of the nearest solved node, a plateau with kinks at its seams that the spline
interpolates with large curvatures (so far off a large part a closest-point query may not
converge).
"""

from __future__ import annotations

import numpy as np
import scipy.ndimage as ndi
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def _second_differences(ny: int, nx: int, dx: float, dy: float) -> sp.csr_matrix:
    """Rows of z_xx, z_yy (√1 weights) and z_xy (√2) on the (ny, nx) node grid, scaled by
    dx·dy so the entries are O(1) [-]."""
    index = np.arange(ny * nx).reshape(ny, nx)
    rows, cols, vals = [], [], []
    count = 0

    def add(stencil: list[tuple[np.ndarray, float]]) -> None:
        nonlocal count
        n = stencil[0][0].size
        r = count + np.arange(n)
        for idx, weight in stencil:
            rows.append(r)
            cols.append(idx.ravel())
            vals.append(np.full(n, weight))
        count += n

    if nx >= 3:
        w = dy / dx
        add([(index[:, :-2], w), (index[:, 1:-1], -2.0 * w), (index[:, 2:], w)])
    if ny >= 3:
        w = dx / dy
        add([(index[:-2, :], w), (index[1:-1, :], -2.0 * w), (index[2:, :], w)])
    if nx >= 2 and ny >= 2:
        w = np.sqrt(2.0)
        add([(index[:-1, :-1], w), (index[:-1, 1:], -w), (index[1:, :-1], -w),
             (index[1:, 1:], w)])
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(count, ny * nx))


FILL_ALL_MAX_NODES = 50_000
"""Up to this many unknown nodes all are solved for (module docstring)."""

FILL_BAND_CELLS = 24
"""On larger grids, unknown nodes within this many cells of the data are solved for; beyond,
a plateau."""


def fill_missing(z: np.ndarray, known: np.ndarray, spacing_m: tuple[float, float],
                 band_cells: int | None = None) -> np.ndarray:
    """``z`` (ny, nx) [m] with the nodes where ``known`` is False replaced by the
    minimum-curvature fill (module docstring); ``spacing_m`` = (dx, dy) [m]. ``band_cells``
    None: every unknown node if at most ``FILL_ALL_MAX_NODES``, else ``FILL_BAND_CELLS``.
    Needs at least three known nodes not on one line."""
    z = np.asarray(z, dtype=float)
    known = np.asarray(known, dtype=bool)
    if z.shape != known.shape or z.ndim != 2:
        raise ValueError(f"z and known must be 2-D arrays of one shape, got {z.shape} and "
                         f"{known.shape}")
    if known.all():
        return z.copy()
    if not np.isfinite(z[known]).all():
        raise ValueError("every known height must be finite")
    if known.sum() < 3:
        raise ValueError("the fill needs at least three known heights")
    if band_cells is None:
        band_cells = z.size if (~known).sum() <= FILL_ALL_MAX_NODES else FILL_BAND_CELLS
    distance_cells = ndi.distance_transform_edt(~known)
    enclosed = ndi.binary_fill_holes(known)  # holes in the data are always solved for
    band = ~known & ((distance_cells <= band_cells) | enclosed)
    D = _second_differences(*z.shape, *spacing_m)
    far = (~known & ~band).ravel()
    if far.any():  # only the energy rows whose stencil lies in the data and the band
        D = D[np.flatnonzero(np.diff((D[:, far] != 0).tocsr().indptr) == 0)]
    flat_known, flat_band = known.ravel(), band.ravel()
    D_band = D[:, flat_band]
    rhs = -(D[:, flat_known] @ z.ravel()[flat_known])
    normal = (D_band.T @ D_band).tocsc()
    solution = spla.spsolve(normal, D_band.T @ rhs)
    if not np.all(np.isfinite(solution)):
        raise ValueError("the minimum-curvature fill is singular: the known heights lie on "
                         "one line")
    filled = z.ravel().copy()
    filled[flat_band] = solution
    filled = filled.reshape(z.shape)
    if far.any():
        _, (iy, ix) = ndi.distance_transform_edt(~(known | band), return_indices=True)
        filled = filled[iy, ix]
    return filled
