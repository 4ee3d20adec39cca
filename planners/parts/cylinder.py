"""A built-in part: a convex cylinder section (axis along y), in closed form."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from planners.parts.arc_profile import ArcProfile
from planners.parts.surface import HeightSurface, rectangle_edge_distance


@dataclass(frozen=True)
class CylinderSection(HeightSurface):
    """A section of a circular cylinder whose axis runs along y:
    z = h(x, y) = top − R + √(R² − x²) over |x| ≤ chord/2, |y| ≤ length/2, in the part frame
    [m] (z up, the approach direction).

    Beyond the footprint the circle is continued by its osculating parabola from
    |x| = (chord/2 + R) / 2 on (``ArcProfile``). Defaults: R = 0.3 m, 0.26 x 0.5 m, the crest
    0.08 m and the long edges 0.050 m above the origin, the edge slope 26°.
    """

    radius_m: float = 0.30
    chord_m: float = 0.26  # along x, across the axis
    length_m: float = 0.50  # along y, the axis
    top_height_m: float = 0.08

    def __post_init__(self) -> None:
        for name in ("radius_m", "chord_m", "length_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"CylinderSection.{name} must be positive, got {value}")
        if not 0.5 * self.chord_m < self.radius_m:
            raise ValueError(f"CylinderSection.chord_m / 2 must be below radius_m = "
                             f"{self.radius_m}, got chord_m = {self.chord_m}")
        if not np.isfinite(self.top_height_m):
            raise ValueError(f"CylinderSection.top_height_m must be finite, got "
                             f"{self.top_height_m}")

    @cached_property
    def _profile(self) -> ArcProfile:
        return ArcProfile(self.radius_m, 0.5 * (0.5 * self.chord_m + self.radius_m))

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:  # type: ignore[override]
        return (-0.5 * self.chord_m, 0.5 * self.chord_m, -0.5 * self.length_m,
                0.5 * self.length_m)

    def edge_distance_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return rectangle_edge_distance(x, y, 0.5 * self.chord_m, 0.5 * self.length_m)

    def derivatives(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        f, f1, f2 = self._profile.values(x)
        zero = np.zeros_like(f)
        return (f + (self.top_height_m - self.radius_m), f1, zero, f2, zero, zero.copy())

    def derivatives_at(self, x: float, y: float) -> tuple[float, float, float, float, float,
                                                            float]:
        f, f1, f2 = self._profile.values_at(x)
        return f + (self.top_height_m - self.radius_m), f1, 0.0, f2, 0.0, 0.0
