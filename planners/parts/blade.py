"""The default part: a twisted, bowed, tapered blade with a cambered section, in closed form."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planners.parts.surface import HeightSurface, rectangle_edge_distance


@dataclass(frozen=True)
class BladeGeometry(HeightSurface):
    """Upper surface z = h(x, y) of an airfoil-like blade, in the part frame [m]: x along the
    chord, y along the span, z up out of the surface (the approach direction).

    h = T(y) (1 - ξ²)(1 + camber ξ) - x tan(twist η) - bow η², with ξ = x / (chord/2),
    η = y / (span/2), T(y) = thickness (1 - taper η): an asymmetric (cambered) section whose
    thickness tapers along the span, twisted about the span axis by up to ``twist_rad`` at the
    tips, and bowed down towards the tips by ``bow_m``. The footprint is the chord × span
    rectangle.
    """

    chord_m: float = 0.24
    span_m: float = 0.60
    thickness_m: float = 0.04
    camber: float = 0.25
    taper: float = 0.3
    twist_rad: float = float(np.deg2rad(12.0))
    bow_m: float = 0.02

    def __post_init__(self) -> None:
        for name in ("chord_m", "span_m", "thickness_m"):
            if not getattr(self, name) > 0.0:
                raise ValueError(
                    f"BladeGeometry.{name} must be positive, got {getattr(self, name)}")

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:  # type: ignore[override]
        return (-0.5 * self.chord_m, 0.5 * self.chord_m, -0.5 * self.span_m, 0.5 * self.span_m)

    def edge_distance_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return rectangle_edge_distance(x, y, 0.5 * self.chord_m, 0.5 * self.span_m)

    def derivatives(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        a, b = 2.0 / self.chord_m, 2.0 / self.span_m
        xi, eta = x * a, y * b
        c = self.camber
        section = (1.0 - xi**2) * (1.0 + c * xi)
        dsection = -2.0 * xi * (1.0 + c * xi) + c * (1.0 - xi**2)
        d2section = -2.0 * (1.0 + c * xi) - 4.0 * c * xi
        thickness = self.thickness_m * (1.0 - self.taper * eta)
        tan_t = np.tan(self.twist_rad * eta)
        sec2 = 1.0 + tan_t * tan_t
        h = thickness * section - x * tan_t - self.bow_m * eta**2
        h_x = thickness * dsection * a - tan_t
        h_y = (-self.thickness_m * self.taper * b * section - x * self.twist_rad * b * sec2
               - 2.0 * self.bow_m * eta * b)
        h_xx = thickness * d2section * a * a
        h_xy = -self.thickness_m * self.taper * b * dsection * a - self.twist_rad * b * sec2
        h_yy = -x * (self.twist_rad * b) ** 2 * 2.0 * sec2 * tan_t - 2.0 * self.bow_m * b * b
        return h, h_x, h_y, h_xx, h_xy, h_yy

    def derivatives_at(self, x: float, y: float) -> tuple[float, float, float, float, float,
                                                            float]:
        a, b = 2.0 / self.chord_m, 2.0 / self.span_m
        xi, eta = x * a, y * b
        c = self.camber
        section = (1.0 - xi * xi) * (1.0 + c * xi)
        dsection = -2.0 * xi * (1.0 + c * xi) + c * (1.0 - xi * xi)
        d2section = -2.0 * (1.0 + c * xi) - 4.0 * c * xi
        thickness = self.thickness_m * (1.0 - self.taper * eta)
        tan_t = math.tan(self.twist_rad * eta)
        sec2 = 1.0 + tan_t * tan_t
        h = thickness * section - x * tan_t - self.bow_m * eta * eta
        h_x = thickness * dsection * a - tan_t
        h_y = (-self.thickness_m * self.taper * b * section - x * self.twist_rad * b * sec2
               - 2.0 * self.bow_m * eta * b)
        h_xx = thickness * d2section * a * a
        h_xy = -self.thickness_m * self.taper * b * dsection * a - self.twist_rad * b * sec2
        h_yy = -x * (self.twist_rad * b) ** 2 * 2.0 * sec2 * tan_t - 2.0 * self.bow_m * b * b
        return h, h_x, h_y, h_xx, h_xy, h_yy
