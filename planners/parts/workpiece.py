"""A part placed in the robot's base (world) frame, with the closest-point queries the planner,
the env and the metrics share.

``Workpiece.surface`` is the part's finishing side as a ``HeightSurface`` in its surface frame
(z along the approach direction); ``R_world_workpiece``, ``p_world_workpiece`` place that frame
in the world: ``p_world = R_world_workpiece @ p_surface + p_world_workpiece``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from scipy.spatial.transform import Rotation

from planners.parts.surface import HeightSurface


@dataclass(frozen=True)
class SurfaceProjection:
    """Closest point of the surface to a query point, all in the world frame."""

    point_world: np.ndarray  # (3,) [m]
    normal_world: np.ndarray  # (3,) unit outward normal
    signed_distance_m: float  # > 0 above (outside) the surface
    chord_span_m: np.ndarray  # (2,) surface-frame (x, y) of the foot point [m]


def placement_pose(placement: tuple[float, ...] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(p_world [m], R_world) of a placement (x, y, z) or (x, y, z, rx, ry, rz): a position in
    the robot base frame [m] and a rotation by extrinsic x-y-z (roll-pitch-yaw) angles [rad]."""
    values = np.asarray(placement, dtype=float).reshape(-1)
    if values.size not in (3, 6) or not np.all(np.isfinite(values)):
        raise ValueError(f"placement must be 3 (x y z [m]) or 6 (x y z [m] rx ry rz [rad]) "
                         f"finite numbers, got {placement!r}")
    rotation = values[3:] if values.size == 6 else np.zeros(3)
    return values[:3].copy(), Rotation.from_euler("xyz", rotation).as_matrix()


@dataclass(frozen=True)
class Workpiece:
    """A part's finishing side (``surface``) placed in the world:
    ``p_world = R_world_workpiece @ p_surface + p_world_workpiece``."""

    surface: HeightSurface
    p_world_workpiece: np.ndarray
    R_world_workpiece: np.ndarray
    name: str = "part"  # for messages and figures

    def __post_init__(self) -> None:
        p = np.asarray(self.p_world_workpiece, dtype=float)
        R = np.asarray(self.R_world_workpiece, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"p_world_workpiece must be a finite 3-vector, got {p!r}")
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) \
                or np.linalg.det(R) <= 0.0:
            raise ValueError("R_world_workpiece must be a rotation matrix")
        object.__setattr__(self, "p_world_workpiece", p)  # normalize the inputs' dtype
        object.__setattr__(self, "R_world_workpiece", R)

    @classmethod
    def placed(cls, surface: HeightSurface, placement: tuple[float, ...] | np.ndarray,
               name: str = "part") -> Workpiece:
        """``surface`` at ``placement`` (``placement_pose``)."""
        p, R = placement_pose(placement)
        return cls(surface, p, R, name)

    def displaced(self, translation_m: np.ndarray, rpy_rad: np.ndarray) -> Workpiece:
        """The same part moved by ``translation_m`` (world) and rotated by ``rpy_rad`` about
        its own origin (extrinsic x-y-z angles, world axes): a registration error."""
        dR = Rotation.from_euler("xyz", np.asarray(rpy_rad, dtype=float)).as_matrix()
        return replace(
            self,
            p_world_workpiece=self.p_world_workpiece + np.asarray(translation_m, dtype=float),
            R_world_workpiece=dR @ self.R_world_workpiece,
        )

    def to_local(self, p_world: np.ndarray) -> np.ndarray:
        """World points (..., 3) in the surface frame [m]."""
        return (np.asarray(p_world) - self.p_world_workpiece) @ self.R_world_workpiece

    def to_world(self, p_local: np.ndarray) -> np.ndarray:
        """Surface-frame points (..., 3) in the world frame [m]."""
        return np.asarray(p_local) @ self.R_world_workpiece.T + self.p_world_workpiece

    def surface_point(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World point (..., 3) and unit outward normal (..., 3) at surface-frame (x, y) [m]."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        local = np.stack([x, y, self.surface.height(x, y)], axis=-1)
        return self.to_world(local), self.surface.normal(x, y) @ self.R_world_workpiece.T

    def closest_point(
        self, p_world: np.ndarray, guess_chord_span_m: np.ndarray | None = None,
        iterations: int = 30,
    ) -> SurfaceProjection:
        """Foot point of ``p_world`` on the surface (``HeightSurface.foot_point``) from
        ``guess_chord_span_m`` (surface-frame x, y; default: the point's own). Plain floats:
        this runs at every env step."""
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._rotation_rows
        ox, oy, oz = self._origin
        wx, wy, wz = (float(v) for v in p_world)
        wx, wy, wz = wx - ox, wy - oy, wz - oz
        px = r00 * wx + r10 * wy + r20 * wz  # p_local = R^T (p_world - o)
        py = r01 * wx + r11 * wy + r21 * wz
        pz = r02 * wx + r12 * wy + r22 * wz
        x, y = (px, py) if guess_chord_span_m is None else (
            float(guess_chord_span_m[0]), float(guess_chord_span_m[1]))
        x, y, h, nx, ny, nz = self.surface.foot_point(px, py, pz, x, y, iterations)
        distance = (px - x) * nx + (py - y) * ny + (pz - h) * nz
        return SurfaceProjection(
            point_world=np.array([r00 * x + r01 * y + r02 * h + ox,
                                  r10 * x + r11 * y + r12 * h + oy,
                                  r20 * x + r21 * y + r22 * h + oz]),
            normal_world=np.array([r00 * nx + r01 * ny + r02 * nz, r10 * nx + r11 * ny + r12 * nz,
                                   r20 * nx + r21 * ny + r22 * nz]),
            signed_distance_m=distance,
            chord_span_m=np.array([x, y]),
        )

    @cached_property
    def _rotation_rows(self) -> list[list[float]]:
        """R_world_workpiece as Python lists (the scalar fast path of ``closest_point``)."""
        return self.R_world_workpiece.tolist()

    @cached_property
    def _origin(self) -> list[float]:
        return self.p_world_workpiece.tolist()

    def heightfield(
        self, nrow: int, ncol: int
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """Samples for a MuJoCo heightfield over the footprint's bounding rectangle.

        Returns ``(data, size, z_offset)``: ``data`` (nrow, ncol) normalized to [0, 1], rows along
        y and columns along x as MuJoCo expects; ``size`` the hfield ``size`` attribute
        (radius_x, radius_y, elevation_z, base_z) [m]; ``z_offset`` the height of data = 0 in the
        surface frame [m] (the geom's z position), with the geom centred at the rectangle's
        centre (``heightfield_centre_m``). Samples outside the footprint are set to the lowest
        height inside it, so no phantom surface stands where the part has none.
        """
        x, y = self.heightfield_axes(nrow, ncol)
        X, Y = np.meshgrid(x, y)
        heights = self.surface.height(X, Y)
        inside = self.surface.inside(X, Y)
        if not inside.any():
            raise ValueError("the heightfield grid has no sample inside the part's footprint")
        low, high = float(heights[inside].min()), float(heights[inside].max())
        heights = np.where(inside, heights, low)
        span = max(high - low, 1e-6)  # a flat part still needs a positive elevation range
        data = (heights - low) / span
        base = 0.02  # solid thickness below the lowest point [m]
        x0, x1, y0, y1 = self.surface.bounds_m
        return data, np.array([0.5 * (x1 - x0), 0.5 * (y1 - y0), span, base]), low

    def heightfield_axes(self, nrow: int, ncol: int) -> tuple[np.ndarray, np.ndarray]:
        """Surface-frame x (ncol,) and y (nrow,) of the heightfield samples [m]."""
        x0, x1, y0, y1 = self.surface.bounds_m
        return np.linspace(x0, x1, ncol), np.linspace(y0, y1, nrow)

    @property
    def heightfield_centre_m(self) -> np.ndarray:
        """Surface-frame (x, y) of the heightfield geom's centre [m]."""
        x0, x1, y0, y1 = self.surface.bounds_m
        return np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)])

    @property
    def extent_m(self) -> float:
        """Diagonal of the footprint's bounding rectangle [m] (a size scale)."""
        x0, x1, y0, y1 = self.surface.bounds_m
        return math.hypot(x1 - x0, y1 - y0)
