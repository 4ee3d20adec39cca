"""A built-in part: a doubly curved saddle panel, in closed form."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.parts.surface import HeightSurface, rectangle_edge_distance


@dataclass(frozen=True)
class SaddlePanel(HeightSurface):
    """z = h(x, y) = centre_height − x² / (2 R_x) + y² / (2 R_y) over the rectangle
    |x| ≤ width/2, |y| ≤ length/2, in the part frame [m] (z up, the approach direction).

    Convex across x (curvature radius ``convex_radius_m`` at the centre), concave along y
    (``concave_radius_m``): both radii are far above a 15 mm polishing pad's, so the pad touches
    at one point everywhere. Defaults: 0.3 x 0.4 m, heights 0.0375-0.0933 m above the origin.
    """

    width_m: float = 0.30  # along x
    length_m: float = 0.40  # along y
    convex_radius_m: float = 0.5  # R_x
    concave_radius_m: float = 0.6  # R_y
    centre_height_m: float = 0.06

    def __post_init__(self) -> None:
        for name in ("width_m", "length_m", "convex_radius_m", "concave_radius_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"SaddlePanel.{name} must be positive, got {value}")
        if not np.isfinite(self.centre_height_m):
            raise ValueError(f"SaddlePanel.centre_height_m must be finite, got "
                             f"{self.centre_height_m}")

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:  # type: ignore[override]
        return (-0.5 * self.width_m, 0.5 * self.width_m, -0.5 * self.length_m,
                0.5 * self.length_m)

    def edge_distance_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return rectangle_edge_distance(x, y, 0.5 * self.width_m, 0.5 * self.length_m)

    def derivatives(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        kx, ky = 1.0 / self.convex_radius_m, 1.0 / self.concave_radius_m
        h = self.centre_height_m - 0.5 * kx * x * x + 0.5 * ky * y * y
        return (h, -kx * x, ky * y, np.full_like(x, -kx), np.zeros_like(x), np.full_like(x, ky))

    def derivatives_at(self, x: float, y: float) -> tuple[float, float, float, float, float,
                                                            float]:
        kx, ky = 1.0 / self.convex_radius_m, 1.0 / self.concave_radius_m
        return (self.centre_height_m - 0.5 * kx * x * x + 0.5 * ky * y * y, -kx * x, ky * y,
                -kx, 0.0, ky)
