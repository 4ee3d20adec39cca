"""The finishing side of a part as a height function over the approach plane.

Every part, analytic or measured, is finished from one approach direction, and what the tool
can reach from there is a height function: z = h(x, y) in the part's *surface frame*, whose z
axis is the approach direction (pointing out of the part, towards the tool) and whose x, y span
the approach plane [m]. ``HeightSurface`` is that contract: height, first and second
derivatives (vectorized, and a scalar fast path for the control loop), and the footprint where
the surface exists, as a signed distance to its edge in the x-y plane.

Normals, curvatures and closest points are derived here once for every kind of part.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np


class HeightSurface(ABC):
    """z = h(x, y) over a footprint in the x-y plane of the surface frame [m].

    Subclasses implement ``derivatives`` (vectorized), ``derivatives_at`` (one point, plain
    floats: it runs at every env step) and ``edge_distance_m``, and set ``bounds_m``.
    """

    #: (x_min, x_max, y_min, y_max) of the footprint [m]
    bounds_m: tuple[float, float, float, float]

    @abstractmethod
    def derivatives(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
        """(h, h_x, h_y, h_xx, h_xy, h_yy) at (x, y) [m, -, -, 1/m, 1/m, 1/m] (broadcast)."""

    @abstractmethod
    def derivatives_at(self, x: float, y: float) -> tuple[float, float, float, float, float,
                                                            float]:
        """``derivatives`` at one point, in plain floats."""

    @abstractmethod
    def edge_distance_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Distance [m] from (x, y) to the footprint's edge in the x-y plane: > 0 inside."""

    # ------------------------------------------------------------------ derived quantities
    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """h(x, y) [m]."""
        return self.derivatives(x, y)[0]

    def gradient(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(h_x, h_y), dimensionless."""
        return self.derivatives(x, y)[1:3]

    def hessian(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(h_xx, h_xy, h_yy) [1/m]."""
        return self.derivatives(x, y)[3:6]

    def normal(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Unit outward normal (..., 3) in the surface frame: (-h_x, -h_y, 1) / norm."""
        h_x, h_y = self.gradient(x, y)
        n = np.stack(np.broadcast_arrays(-h_x, -h_y, np.ones_like(h_x)), axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def principal_curvatures(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray,
                                                                             np.ndarray]:
        """(κ_1 ≥ κ_2) [1/m] of the graph z = h(x, y), positive where the surface bends away
        from its outward normal (a convex dome: both negative; a bowl: both positive).

        Shape operator from the first and second fundamental forms of the graph:
        E = 1 + h_x², F = h_x h_y, G = 1 + h_y², (L, M, N) = (h_xx, h_xy, h_yy) / √(1 + |∇h|²);
        mean H = (EN + GL − 2FM) / (2(EG − F²)), Gaussian K = (LN − M²) / (EG − F²).
        """
        _, h_x, h_y, h_xx, h_xy, h_yy = self.derivatives(x, y)
        w = np.sqrt(1.0 + h_x * h_x + h_y * h_y)
        E, F, G = 1.0 + h_x * h_x, h_x * h_y, 1.0 + h_y * h_y
        L, M, N = h_xx / w, h_xy / w, h_yy / w
        det = E * G - F * F
        mean = (E * N + G * L - 2.0 * F * M) / (2.0 * det)
        gauss = (L * N - M * M) / det
        root = np.sqrt(np.maximum(mean * mean - gauss, 0.0))
        return mean + root, mean - root

    def inside(self, x: np.ndarray, y: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """Whether (x, y) lies in the footprint at least ``margin_m`` [m] from its edge."""
        return self.edge_distance_m(x, y) >= margin_m

    def foot_point(self, px: float, py: float, pz: float, x: float, y: float,
                   iterations: int = 30) -> tuple[float, float, float, float, float, float]:
        """Foot point of (px, py, pz) on the surface (surface frame, plain floats): Newton on
        the squared distance over (x, y) from the guess (x, y); a gradient step where the
        Hessian is not positive definite. Returns (x, y, h, n_x, n_y, n_z), n the unit
        outward normal at the foot."""
        for _ in range(iterations):
            h, h_x, h_y, h_xx, h_xy, h_yy = self.derivatives_at(x, y)
            dz = h - pz
            g0 = x - px + dz * h_x
            g1 = y - py + dz * h_y
            a00 = 1.0 + h_x * h_x + dz * h_xx
            a01 = h_x * h_y + dz * h_xy
            a11 = 1.0 + h_y * h_y + dz * h_yy
            det = a00 * a11 - a01 * a01
            if det <= 1e-12 or a00 <= 0.0:  # not convex here: gradient step
                dx, dy = g0, g1
            else:
                dx, dy = (a11 * g0 - a01 * g1) / det, (a00 * g1 - a01 * g0) / det
            x -= dx
            y -= dy
            if dx * dx + dy * dy < 1e-24:
                break
        h, h_x, h_y = self.derivatives_at(x, y)[:3]
        inv = 1.0 / math.sqrt(h_x * h_x + h_y * h_y + 1.0)
        return x, y, h, -h_x * inv, -h_y * inv, inv


def rectangle_edge_distance(x: np.ndarray, y: np.ndarray, half_x: float,
                            half_y: float) -> np.ndarray:
    """Signed distance [m] to the edge of the rectangle |x| ≤ half_x, |y| ≤ half_y (> 0 in)."""
    dx = half_x - np.abs(np.asarray(x, dtype=float))
    dy = half_y - np.abs(np.asarray(y, dtype=float))
    inside = np.minimum(dx, dy)
    outside = -np.hypot(np.minimum(dx, 0.0), np.minimum(dy, 0.0))
    return np.where((dx >= 0.0) & (dy >= 0.0), inside, outside)
