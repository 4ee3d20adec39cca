"""A built-in part: a convex dome (a spherical cap), in closed form."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from planners.parts.arc_profile import ArcProfile
from planners.parts.surface import HeightSurface


@dataclass(frozen=True)
class DomeCap(HeightSurface):
    """A spherical cap z = h(x, y) = top − R + √(R² − x² − y²) over the disc
    √(x² + y²) ≤ footprint_radius, in the part frame [m] (z up, the approach direction).

    Beyond the footprint the sphere is continued by its osculating paraboloid of revolution
    from r = (footprint_radius + R) / 2 on (``ArcProfile``), so heights stay finite and smooth
    where Newton iterations step off the part. Defaults: R = 0.35 m, a disc of 0.36 m, the apex
    0.08 m and the rim 0.030 m above the origin, the rim slope 31°.
    """

    sphere_radius_m: float = 0.35
    footprint_radius_m: float = 0.18
    top_height_m: float = 0.08

    def __post_init__(self) -> None:
        if not (np.isfinite(self.sphere_radius_m) and self.sphere_radius_m > 0.0):
            raise ValueError(f"DomeCap.sphere_radius_m must be positive, got "
                             f"{self.sphere_radius_m}")
        if not 0.0 < self.footprint_radius_m < self.sphere_radius_m:
            raise ValueError(f"DomeCap.footprint_radius_m must lie in (0, sphere_radius_m = "
                             f"{self.sphere_radius_m}), got {self.footprint_radius_m}")
        if not np.isfinite(self.top_height_m):
            raise ValueError(f"DomeCap.top_height_m must be finite, got {self.top_height_m}")

    @cached_property
    def _profile(self) -> ArcProfile:
        return ArcProfile(self.sphere_radius_m,
                          0.5 * (self.footprint_radius_m + self.sphere_radius_m))

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:  # type: ignore[override]
        a = self.footprint_radius_m
        return (-a, a, -a, a)

    def edge_distance_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.footprint_radius_m - np.hypot(np.asarray(x, float), np.asarray(y, float))

    def derivatives(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        R2 = self.sphere_radius_m**2
        base = self.top_height_m - self.sphere_radius_m
        r2 = x * x + y * y
        on_sphere = r2 <= self._profile.blend_m**2
        # On the sphere, in x and y (no singularity at the apex).
        s = np.sqrt(np.where(on_sphere, R2 - r2, 1.0))
        s3 = s * s * s
        sphere = (s, -x / s, -y / s, -(R2 - y * y) / s3, -x * y / s3, -(R2 - x * x) / s3)
        # Beyond the blend radius, radial: h = f(r), chain rule (r > 0 there).
        r = np.sqrt(np.where(on_sphere, 1.0, r2))
        f, f1, f2 = self._profile.values(r)
        cx, cy = x / r, y / r
        radial = (f, f1 * cx, f1 * cy, f2 * cx * cx + f1 * cy * cy / r,
                  (f2 - f1 / r) * cx * cy, f2 * cy * cy + f1 * cx * cx / r)
        h, h_x, h_y, h_xx, h_xy, h_yy = (np.where(on_sphere, a, b)
                                          for a, b in zip(sphere, radial, strict=True))
        return h + base, h_x, h_y, h_xx, h_xy, h_yy

    def derivatives_at(self, x: float, y: float) -> tuple[float, float, float, float, float,
                                                            float]:
        R = self.sphere_radius_m
        R2 = R * R
        base = self.top_height_m - R
        r2 = x * x + y * y
        profile = self._profile
        if r2 <= profile.blend_m * profile.blend_m:
            s = math.sqrt(R2 - r2)
            s3 = s * s * s
            return (s + base, -x / s, -y / s, -(R2 - y * y) / s3, -x * y / s3,
                    -(R2 - x * x) / s3)
        r = math.sqrt(r2)
        f, f1, f2 = profile.values_at(r)
        cx, cy = x / r, y / r
        return (f + base, f1 * cx, f1 * cy, f2 * cx * cx + f1 * cy * cy / r,
                (f2 - f1 / r) * cx * cy, f2 * cy * cy + f1 * cx * cx / r)
