"""A measured or meshed part's finishing side: a C² bicubic spline height over a node grid.

``SplineSurface`` interpolates (or, with ``smoothing`` > 0, smooths) heights z[i, j] at
(x[j], y[i]) with scipy's ``RectBivariateSpline`` (cubic in x and y: C² everywhere) and keeps
the footprint (``GridFootprint``) apart from the grid: the grid extends a few cells past the
data, filled by the minimum-curvature fill (``grid_fill``), so heights stay finite and smooth
where Newton iterations step off the part.

Inside a knot cell a bicubic spline *is* a polynomial, so each cell's 16 coefficients in the
cell's scaled coordinates (t, s) ∈ [-1, 1]² are tabulated once (exact: the Taylor
coefficients at the cell's centre, from scipy's derivatives) and both evaluation paths run
Horner sums on them:
``derivatives`` vectorized in numpy, ``derivatives_at`` in plain floats (a few microseconds, for
the env's closest-point Newton iterations). Past the grid each border cell's cubics continue
as their Taylor parabolas at the border (C², growing only quadratically).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import RectBivariateSpline

from planners.parts.footprint import GridFootprint, grid_spacing
from planners.parts.grid_fill import fill_missing
from planners.parts.surface import HeightSurface

PAD_CELLS = 4
"""Cells of filled grid added around the data on each side (``SplineSurface.from_samples``)."""

_FACTORIAL = (1.0, 1.0, 2.0, 6.0)


def _node_cell_to_knot_cell(nodes: np.ndarray, knots: np.ndarray) -> list[int]:
    """For each node cell [nodes[k], nodes[k+1]] the knot cell holding it (FITPACK places
    knots at data nodes, so each node cell lies in one knot cell)."""
    on_nodes = np.abs(knots[:, None] - nodes[None, :]).min(axis=1)
    if on_nodes.max() > 1e-9 * (nodes[-1] - nodes[0]):
        raise RuntimeError("the spline's knots do not lie on the grid's nodes")
    mid = 0.5 * (nodes[1:] + nodes[:-1])
    return np.clip(np.searchsorted(knots, mid, side="right") - 1, 0, knots.size - 2).tolist()


def _cell_polynomials(spline: RectBivariateSpline) -> tuple[np.ndarray, ...]:
    """Knots, cell centres, inverse half-widths and (ncx, ncy, 16) coefficients a[m*4 + n] of
    t^m s^n of each knot cell: the Taylor coefficients at the cell's centre,
    ∂ˣᵐ∂ʸⁿh · hxᵐ hyⁿ / (m! n!), from scipy's own derivative evaluation. FITPACK evaluates
    derivatives up to second order per axis; the third is the slope of the second across the
    cell (linear there), from its values at the cell's knots (continuous there: C²). Fitting
    values at points inside the cell instead amplifies their round-off by the fit's
    conditioning, a digit lost on the second derivatives."""
    tx, ty = (np.unique(np.asarray(k, dtype=float)) for k in spline.get_knots())
    cx, cy = 0.5 * (tx[1:] + tx[:-1]), 0.5 * (ty[1:] + ty[:-1])
    hx, hy = 0.5 * np.diff(tx), 0.5 * np.diff(ty)
    coef = np.empty((cx.size, cy.size, 16))
    for m in range(4):
        for n in range(4):
            d = spline(tx if m == 3 else cx, ty if n == 3 else cy, dx=min(m, 2), dy=min(n, 2),
                       grid=True)
            if m == 3:
                d = np.diff(d, axis=0) / (2.0 * hx[:, None])
            if n == 3:
                d = np.diff(d, axis=1) / (2.0 * hy[None, :])
            coef[:, :, 4 * m + n] = (d * hx[:, None] ** m * hy[None, :] ** n
                                     / (_FACTORIAL[m] * _FACTORIAL[n]))
    return tx, ty, cx, cy, 1.0 / hx, 1.0 / hy, np.ascontiguousarray(coef)


@dataclass(frozen=True, eq=False)
class SplineSurface(HeightSurface):
    """z = h(x, y) [m] in the surface frame: a bicubic spline through finite heights
    ``z_m`` (ny, nx) at (``x_m`` (nx,), ``y_m`` (ny,)) [m], evenly spaced, with the footprint
    ``footprint`` (ny, nx) (module docstring). ``smoothing`` is ``RectBivariateSpline``'s ``s``
    [m²] (0: interpolate). ``name`` is for messages."""

    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    footprint: np.ndarray
    smoothing: float = 0.0
    name: str = "spline surface"

    def __post_init__(self) -> None:
        x = np.asarray(self.x_m, dtype=float)
        y = np.asarray(self.y_m, dtype=float)
        z = np.asarray(self.z_m, dtype=float)
        grid_spacing(x, y)  # raises unless evenly spaced and increasing
        if x.size < 4 or y.size < 4:
            raise ValueError(f"{self.name}: a bicubic spline needs >= 4 nodes along x and y, "
                             f"got {x.size} x {y.size}")
        if z.shape != (y.size, x.size):
            raise ValueError(f"{self.name}: z_m must have shape (ny, nx) = {(y.size, x.size)}, "
                             f"got {z.shape}")
        if not np.all(np.isfinite(z)):
            raise ValueError(f"{self.name}: every height of the spline grid must be finite "
                             "(use SplineSurface.from_samples to fill nodes without data)")
        if not (np.isfinite(self.smoothing) and self.smoothing >= 0.0):
            raise ValueError(f"{self.name}: smoothing must be >= 0, got {self.smoothing}")
        footprint = GridFootprint(x, y, self.footprint)
        spline = RectBivariateSpline(x, y, z.T, kx=3, ky=3, s=self.smoothing)
        tx, ty, cx, cy, rx, ry, coef = _cell_polynomials(spline)
        for key, value in (("x_m", x), ("y_m", y), ("z_m", z), ("footprint", footprint.mask),
                           ("_grid_footprint", footprint), ("_spline", spline),
                           ("_tx", tx), ("_ty", ty), ("_cx", cx), ("_cy", cy), ("_rx", rx),
                           ("_ry", ry), ("_coef", coef),
                           ("_x_index", (float(x[0]), 1.0 / float(x[1] - x[0]), x.size - 2,
                                         _node_cell_to_knot_cell(x, tx))),
                           ("_y_index", (float(y[0]), 1.0 / float(y[1] - y[0]), y.size - 2,
                                         _node_cell_to_knot_cell(y, ty))),
                           ("_cx_list", cx.tolist()),
                           ("_cy_list", cy.tolist()), ("_rx_list", rx.tolist()),
                           ("_ry_list", ry.tolist()), ("_cell_cache", {})):
            object.__setattr__(self, key, value)

    @classmethod
    def from_samples(cls, x_m: np.ndarray, y_m: np.ndarray, z_m: np.ndarray,
                     footprint: np.ndarray | None = None, *, pad_cells: int = PAD_CELLS,
                     smoothing: float = 0.0, name: str = "spline surface") -> SplineSurface:
        """The surface through heights ``z_m`` (ny, nx) [m] with NaN where there is no data:
        the grid is padded by ``pad_cells`` on each side and every node without data filled
        (``grid_fill.fill_missing``). ``footprint`` (ny, nx) defaults to the nodes with data;
        nodes in it without data (small holes) are filled too."""
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        z = np.asarray(z_m, dtype=float)
        dx, dy = grid_spacing(x, y)
        known = np.isfinite(z)
        footprint = known if footprint is None else np.asarray(footprint, dtype=bool)
        if z.shape != (y.size, x.size) or footprint.shape != z.shape:
            raise ValueError(f"{name}: z_m and footprint must have shape (ny, nx) = "
                             f"{(y.size, x.size)}, got {z.shape} and {footprint.shape}")
        p = int(pad_cells)
        x = np.concatenate([x[0] - dx * np.arange(p, 0, -1), x, x[-1] + dx * np.arange(1, p + 1)])
        y = np.concatenate([y[0] - dy * np.arange(p, 0, -1), y, y[-1] + dy * np.arange(1, p + 1)])
        known = np.pad(known, p, constant_values=False)
        z = fill_missing(np.where(known, np.pad(z, p, constant_values=np.nan), 0.0), known,
                         (dx, dy))
        return cls(x, y, z, np.pad(footprint, p, constant_values=False), smoothing, name)

    # ------------------------------------------------------------------ HeightSurface
    @property
    def bounds_m(self) -> tuple[float, float, float, float]:  # type: ignore[override]
        return self._grid_footprint.bounds_m

    @property
    def spacing_m(self) -> tuple[float, float]:
        """(dx, dy) of the node grid [m]."""
        return self._grid_footprint.spacing_m

    @property
    def spline(self) -> RectBivariateSpline:
        """The scipy spline the cell polynomials come from (for checks)."""
        return self._spline

    def edge_distance_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self._grid_footprint.edge_distance_m(x, y)

    def derivatives(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        i = np.clip(np.searchsorted(self._tx, x, side="right") - 1, 0, self._cx.size - 1)
        j = np.clip(np.searchsorted(self._ty, y, side="right") - 1, 0, self._cy.size - 1)
        rx, ry = self._rx[i], self._ry[j]
        t = (x - self._cx[i]) * rx
        s = (y - self._cy[j]) * ry
        a = np.moveaxis(self._coef[i, j], -1, 0)  # (16, ...)
        # Past the grid (|t| or |s| > 1 in a border cell) each cubic continues as its Taylor
        # parabola at the border: C² there, and growing only quadratically beyond.
        sc = np.clip(s, -1.0, 1.0)
        v = s - sc
        q, q1, q2 = [], [], []
        for m in range(4):
            c0, c1, c2, c3 = a[4 * m], a[4 * m + 1], a[4 * m + 2], a[4 * m + 3]
            f = ((c3 * sc + c2) * sc + c1) * sc + c0
            f1 = (3.0 * c3 * sc + 2.0 * c2) * sc + c1
            f2 = 6.0 * c3 * sc + 2.0 * c2
            q.append(f + (f1 + 0.5 * f2 * v) * v)
            q1.append(f1 + f2 * v)
            q2.append(f2)
        tc = np.clip(t, -1.0, 1.0)
        u = t - tc

        def along_t(c: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            f = ((c[3] * tc + c[2]) * tc + c[1]) * tc + c[0]
            f1 = (3.0 * c[3] * tc + 2.0 * c[2]) * tc + c[1]
            f2 = 6.0 * c[3] * tc + 2.0 * c[2]
            return f + (f1 + 0.5 * f2 * u) * u, f1 + f2 * u, f2

        h, h_t, h_tt = along_t(q)
        h_s, h_ts, _ = along_t(q1)
        h_ss = along_t(q2)[0]
        return h, h_t * rx, h_s * ry, h_tt * rx * rx, h_ts * rx * ry, h_ss * ry * ry

    def derivatives_at(self, x: float, y: float) -> tuple[float, float, float, float, float,
                                                            float]:
        # Knot cell: the node cell by arithmetic, then a table (float rounding at a knot picks
        # a neighbour cell, whose polynomial agrees there to C²).
        x0, inv_dx, last, to_knot = self._x_index
        k = int((x - x0) * inv_dx) if x > x0 else 0
        i = to_knot[k if k < last else last]
        y0, inv_dy, last, to_knot = self._y_index
        k = int((y - y0) * inv_dy) if y > y0 else 0
        j = to_knot[k if k < last else last]
        key = i * 1_000_003 + j
        a = self._cell_cache.get(key)
        if a is None:
            a = self._cell_cache[key] = tuple(self._coef[i, j].tolist())
        rx, ry = self._rx_list[i], self._ry_list[j]
        t = (x - self._cx_list[i]) * rx
        s = (y - self._cy_list[j]) * ry
        if not (-1.0 <= t <= 1.0 and -1.0 <= s <= 1.0):  # past the grid: the continuation
            return tuple(float(v) for v in self.derivatives(x, y))  # type: ignore[return-value]
        (a00, a01, a02, a03, a10, a11, a12, a13, a20, a21, a22, a23, a30, a31, a32, a33) = a
        q0 = ((a03 * s + a02) * s + a01) * s + a00
        q1 = ((a13 * s + a12) * s + a11) * s + a10
        q2 = ((a23 * s + a22) * s + a21) * s + a20
        q3 = ((a33 * s + a32) * s + a31) * s + a30
        d0 = (3.0 * a03 * s + 2.0 * a02) * s + a01
        d1 = (3.0 * a13 * s + 2.0 * a12) * s + a11
        d2 = (3.0 * a23 * s + 2.0 * a22) * s + a21
        d3 = (3.0 * a33 * s + 2.0 * a32) * s + a31
        h = ((q3 * t + q2) * t + q1) * t + q0
        h_t = (3.0 * q3 * t + 2.0 * q2) * t + q1
        h_tt = 6.0 * q3 * t + 2.0 * q2
        h_s = ((d3 * t + d2) * t + d1) * t + d0
        h_ts = (3.0 * d3 * t + 2.0 * d2) * t + d1
        h_ss = (((6.0 * a33 * s + 2.0 * a32) * t + (6.0 * a23 * s + 2.0 * a22)) * t
                + (6.0 * a13 * s + 2.0 * a12)) * t + (6.0 * a03 * s + 2.0 * a02)
        return h, h_t * rx, h_s * ry, h_tt * rx * rx, h_ts * rx * ry, h_ss * ry * ry


