"""Local quadratic regression of binned heights on a node grid (normalized convolution).

At each node e the heights z_n of the nodes n around it, weighted by w_n (the number of
points binned there) and by a Gaussian of the distance, σ = ``sigma_cells``, are fitted by
z ≈ a₀ + a₁X + a₂Y + a₃X² + a₄XY + a₅Y² with (X, Y) = n − e in cells: least squares over the
window, whose normal equations are correlations of w z and w with the separable kernels
g(X) Xᵖ g(Y) Yᵠ (scipy.ndimage, no loop over nodes). Quadratic surfaces are reproduced
exactly, so the smoothing has no curvature bias (a Gaussian mean would sag by σ²Δh/2); noise
falls as 1/√(points in the window).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.ndimage as ndi

_EXPONENTS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))  # basis X^p Y^q


@dataclass(frozen=True, eq=False)
class LocalFit:
    """Per node (ny, nx): height [m], slopes h_x, h_y [-] and ``support`` (the Gaussian-
    weighted number of points in the window); ``valid`` where the fit is well posed."""

    height: np.ndarray
    slope_x: np.ndarray
    slope_y: np.ndarray
    support: np.ndarray
    valid: np.ndarray


def _kernels(sigma_cells: float, max_power: int) -> list[np.ndarray]:
    radius = int(np.ceil(3.0 * sigma_cells))
    X = np.arange(-radius, radius + 1, dtype=float)
    g = np.exp(-0.5 * (X / sigma_cells) ** 2)
    return [g * X**p for p in range(max_power + 1)]


def _correlate(values: np.ndarray, kernels: list[np.ndarray], p: int, q: int) -> np.ndarray:
    """Σ_n values_n g(X)X^p g(Y)Y^q with (X, Y) = n − e: along x (axis 1) then y (axis 0)."""
    along_x = ndi.correlate1d(values, kernels[p], axis=1, mode="constant", cval=0.0)
    return ndi.correlate1d(along_x, kernels[q], axis=0, mode="constant", cval=0.0)


def local_quadratic_fit(weights: np.ndarray, heights: np.ndarray, spacing_m: tuple[float, float],
                        sigma_cells: float, min_support: float = 6.0,
                        max_condition: float = 1e8) -> LocalFit:
    """The fit of the module docstring on a (ny, nx) grid: ``weights`` ≥ 0 (0: no data),
    ``heights`` [m] (ignored where the weight is 0), node ``spacing_m`` (dx, dy) [m]. A node is
    valid where its support is at least ``min_support`` points and its normal equations'
    condition number below ``max_condition``."""
    w = np.asarray(weights, dtype=float)
    z = np.where(w > 0.0, np.asarray(heights, dtype=float), 0.0)
    kernels = _kernels(float(sigma_cells), 4)
    moments = {(p, q): _correlate(w, kernels, p, q)
               for p in range(5) for q in range(5 - p)}
    wz = w * z
    rhs = np.stack([_correlate(wz, kernels, p, q) for p, q in _EXPONENTS], axis=-1)
    gram = np.empty(w.shape + (6, 6))
    for i, (pi, qi) in enumerate(_EXPONENTS):
        for j, (pj, qj) in enumerate(_EXPONENTS):
            gram[..., i, j] = moments[(pi + pj, qi + qj)]
    support = moments[(0, 0)]
    valid = support >= min_support
    coef = np.zeros(w.shape + (6,))
    if valid.any():
        # Scale rows and columns to unit diagonal before judging the conditioning.
        g = gram[valid]
        d = 1.0 / np.sqrt(np.maximum(np.einsum("nii->ni", g), 1e-300))
        g_scaled = g * d[:, :, None] * d[:, None, :]
        eigenvalues = np.linalg.eigvalsh(g_scaled)  # ascending; symmetric positive semi-def.
        ok = eigenvalues[:, 0] * max_condition > eigenvalues[:, -1]
        solved = np.zeros((g.shape[0], 6))
        if ok.any():
            b = rhs[valid][ok] * d[ok]
            solved[ok] = np.linalg.solve(g_scaled[ok], b[..., None])[..., 0] * d[ok]
        coef[valid] = solved
        valid[valid] = ok
    dx, dy = spacing_m
    return LocalFit(np.where(valid, coef[..., 0], np.nan), coef[..., 1] / dx, coef[..., 2] / dy,
                    support, valid)
