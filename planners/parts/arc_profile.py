"""A circular arc as a height profile, continued smoothly beyond the part.

z = f(u) = √(R² − u²) for |u| ≤ u_b (the arc), and beyond the blend abscissa u_b its osculating
parabola f(u_b) + f′(u_b)(|u| − u_b) + ½ f″(u_b)(|u| − u_b)² (C², even in u), so that a part made
of the arc stays finite and smooth where Newton iterations step outside its footprint, up to
and past u = R where the circle itself ends. Units: u, f [m], f′ [-], f″ [1/m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ArcProfile:
    """The arc of radius ``radius_m`` [m], exact for |u| ≤ ``blend_m`` [m] (module docstring)."""

    radius_m: float
    blend_m: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.radius_m) and self.radius_m > 0.0):
            raise ValueError(f"ArcProfile.radius_m must be positive, got {self.radius_m}")
        if not 0.0 < self.blend_m < self.radius_m:
            raise ValueError(f"ArcProfile.blend_m must lie in (0, radius_m = {self.radius_m}), "
                             f"got {self.blend_m}")

    @property
    def _blend_values(self) -> tuple[float, float, float]:
        """(f, f′, f″) at u = u_b."""
        r, b = self.radius_m, self.blend_m
        s = math.sqrt(r * r - b * b)
        return s, -b / s, -r * r / (s * s * s)

    def values(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(f, f′, f″) at u (any shape) [m, -, 1/m]."""
        u = np.asarray(u, dtype=float)
        r, b = self.radius_m, self.blend_m
        f_b, f1_b, f2_b = self._blend_values
        on_arc = np.abs(u) <= b
        s = np.sqrt(np.where(on_arc, r * r - u * u, 1.0))  # 1 off the arc: no 0 division
        excess = np.abs(u) - b
        sign = np.sign(u)
        f = np.where(on_arc, s, f_b + f1_b * excess + 0.5 * f2_b * excess * excess)
        f1 = np.where(on_arc, -u / s, sign * (f1_b + f2_b * excess))
        f2 = np.where(on_arc, -r * r / (s * s * s), f2_b)
        return f, f1, f2

    def values_at(self, u: float) -> tuple[float, float, float]:
        """``values`` at one abscissa, in plain floats."""
        b = self.blend_m
        if -b <= u <= b:
            r2 = self.radius_m * self.radius_m
            s = math.sqrt(r2 - u * u)
            return s, -u / s, -r2 / (s * s * s)
        f_b, f1_b, f2_b = self._blend_values
        excess = abs(u) - b
        sign = 1.0 if u > 0.0 else -1.0
        return (f_b + f1_b * excess + 0.5 * f2_b * excess * excess,
                sign * (f1_b + f2_b * excess), f2_b)
