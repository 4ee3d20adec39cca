"""The workpiece: a twisted, bowed, tapered blade whose upper surface is a height function.

All geometry is analytic (height, gradient, normal, closest point) in the ``workpiece`` frame,
metres: x along the chord, y along the span, z up out of the surface. ``Workpiece`` places it in
the world. MuJoCo collides it as a heightfield sampled from the same function (a mesh would be
collided as its convex hull, which is wrong on the concave flanks).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np


@dataclass(frozen=True)
class BladeGeometry:
    """Upper surface z = h(x, y) of an airfoil-like blade, in the workpiece frame [m].

    h = T(y) (1 - xi^2)(1 + camber xi) - x tan(twist eta) - bow eta^2, with xi = x / (chord/2),
    eta = y / (span/2), T(y) = thickness (1 - taper eta): an asymmetric (cambered) section whose
    thickness tapers along the span, twisted about the span axis by up to ``twist_rad`` at the
    tips, and bowed down towards the tips by ``bow_m``.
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

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Surface height h(x, y) [m] in the workpiece frame."""
        xi, eta = self._xi_eta(x, y)
        section = (1.0 - xi**2) * (1.0 + self.camber * xi)
        thickness = self.thickness_m * (1.0 - self.taper * eta)
        twist = np.tan(self.twist_rad * eta)
        return thickness * section - np.asarray(x) * twist - self.bow_m * eta**2

    def gradient(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dh/dx, dh/dy), dimensionless."""
        x = np.asarray(x, dtype=float)
        xi, eta = self._xi_eta(x, y)
        a, b = 2.0 / self.chord_m, 2.0 / self.span_m
        section = (1.0 - xi**2) * (1.0 + self.camber * xi)
        dsection = -2.0 * xi * (1.0 + self.camber * xi) + self.camber * (1.0 - xi**2)
        thickness = self.thickness_m * (1.0 - self.taper * eta)
        twist = self.twist_rad * eta
        h_x = thickness * dsection * a - np.tan(twist)
        h_y = (
            -self.thickness_m * self.taper * b * section
            - x * self.twist_rad * b / np.cos(twist) ** 2
            - 2.0 * self.bow_m * eta * b
        )
        return h_x, h_y

    def hessian(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(h_xx, h_xy, h_yy) [1/m]."""
        x = np.asarray(x, dtype=float)
        xi, eta = self._xi_eta(x, y)
        a, b = 2.0 / self.chord_m, 2.0 / self.span_m
        dsection = -2.0 * xi * (1.0 + self.camber * xi) + self.camber * (1.0 - xi**2)
        d2section = -2.0 * (1.0 + self.camber * xi) - 4.0 * self.camber * xi
        thickness = self.thickness_m * (1.0 - self.taper * eta)
        twist = self.twist_rad * eta
        sec2 = 1.0 / np.cos(twist) ** 2
        h_xx = thickness * d2section * a * a
        h_xy = -self.thickness_m * self.taper * b * dsection * a - self.twist_rad * b * sec2
        h_yy = (-x * (self.twist_rad * b) ** 2 * 2.0 * sec2 * np.tan(twist)
                - 2.0 * self.bow_m * b * b)
        return h_xx, h_xy, h_yy

    def derivatives_at(self, x: float, y: float) -> tuple[float, float, float, float, float, float]:
        """(h, h_x, h_y, h_xx, h_xy, h_yy) at one point, in plain floats (fast scalar path of
        ``height``, ``gradient`` and ``hessian``)."""
        a, b = 2.0 / self.chord_m, 2.0 / self.span_m
        xi, eta = x * a, y * b
        c = self.camber
        section = (1.0 - xi * xi) * (1.0 + c * xi)
        dsection = -2.0 * xi * (1.0 + c * xi) + c * (1.0 - xi * xi)
        d2section = -2.0 * (1.0 + c * xi) - 4.0 * c * xi
        thickness = self.thickness_m * (1.0 - self.taper * eta)
        twist = self.twist_rad * eta
        tan_t = math.tan(twist)
        sec2 = 1.0 + tan_t * tan_t
        h = thickness * section - x * tan_t - self.bow_m * eta * eta
        h_x = thickness * dsection * a - tan_t
        h_y = (-self.thickness_m * self.taper * b * section - x * self.twist_rad * b * sec2
               - 2.0 * self.bow_m * eta * b)
        h_xx = thickness * d2section * a * a
        h_xy = -self.thickness_m * self.taper * b * dsection * a - self.twist_rad * b * sec2
        h_yy = -x * (self.twist_rad * b) ** 2 * 2.0 * sec2 * tan_t - 2.0 * self.bow_m * b * b
        return h, h_x, h_y, h_xx, h_xy, h_yy

    def normal(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Unit outward normal (..., 3) in the workpiece frame."""
        h_x, h_y = self.gradient(x, y)
        n = np.stack(np.broadcast_arrays(-h_x, -h_y, np.ones_like(h_x)), axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def _xi_eta(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(x) * (2.0 / self.chord_m), np.asarray(y) * (2.0 / self.span_m)


@dataclass(frozen=True)
class SurfaceProjection:
    """Closest point of the surface to a query point, all in the world frame."""

    point_world: np.ndarray  # (3,) [m]
    normal_world: np.ndarray  # (3,) unit outward normal
    signed_distance_m: float  # > 0 above (outside) the surface
    chord_span_m: np.ndarray  # (2,) workpiece-frame (x, y) of the foot point [m]


def _rotation_rpy(rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


@dataclass(frozen=True)
class Workpiece:
    """A blade placed in the world:
    ``p_world = R_world_workpiece @ p_workpiece + p_world_workpiece``."""

    geometry: BladeGeometry = field(default_factory=BladeGeometry)
    p_world_workpiece: np.ndarray = field(default_factory=lambda: np.array([0.85, 0.0, 0.05]))
    R_world_workpiece: np.ndarray = field(default_factory=lambda: np.eye(3))

    def displaced(self, translation_m: np.ndarray, rpy_rad: np.ndarray) -> Workpiece:
        """The same blade moved by ``translation_m`` (world) and rotated by ``rpy_rad`` about its
        own origin (roll-pitch-yaw, world axes): a registration error."""
        dR = _rotation_rpy(np.asarray(rpy_rad, dtype=float))
        return replace(
            self,
            p_world_workpiece=self.p_world_workpiece + np.asarray(translation_m, dtype=float),
            R_world_workpiece=dR @ self.R_world_workpiece,
        )

    def to_local(self, p_world: np.ndarray) -> np.ndarray:
        return (np.asarray(p_world) - self.p_world_workpiece) @ self.R_world_workpiece

    def to_world(self, p_local: np.ndarray) -> np.ndarray:
        return np.asarray(p_local) @ self.R_world_workpiece.T + self.p_world_workpiece

    def surface_point(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World point (..., 3) and unit outward normal (..., 3) at chord/span coordinates [m]."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        local = np.stack([x, y, self.geometry.height(x, y)], axis=-1)
        return self.to_world(local), self.geometry.normal(x, y) @ self.R_world_workpiece.T

    def closest_point(
        self, p_world: np.ndarray, guess_chord_span_m: np.ndarray | None = None,
        iterations: int = 30,
    ) -> SurfaceProjection:
        """Foot point of ``p_world`` on the surface: Newton on the squared distance over the
        chord/span coordinates, from ``guess_chord_span_m`` (default: the point's own x, y).
        Plain floats: this runs at every env step."""
        rows, origin = self._pose_lists()
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rows
        ox, oy, oz = origin
        wx, wy, wz = (float(v) for v in p_world)
        wx, wy, wz = wx - ox, wy - oy, wz - oz
        px = r00 * wx + r10 * wy + r20 * wz  # p_local = R^T (p_world - o)
        py = r01 * wx + r11 * wy + r21 * wz
        pz = r02 * wx + r12 * wy + r22 * wz
        x, y = (px, py) if guess_chord_span_m is None else (
            float(guess_chord_span_m[0]), float(guess_chord_span_m[1]))
        g = self.geometry
        for _ in range(iterations):
            h, h_x, h_y, h_xx, h_xy, h_yy = g.derivatives_at(x, y)
            dz = h - pz
            g0 = x - px + dz * h_x
            g1 = y - py + dz * h_y
            a00 = 1.0 + h_x * h_x + dz * h_xx
            a01 = h_x * h_y + dz * h_xy
            a11 = 1.0 + h_y * h_y + dz * h_yy
            det = a00 * a11 - a01 * a01
            if det <= 1e-12:  # not convex here: gradient step
                dx, dy = g0, g1
            else:
                dx, dy = (a11 * g0 - a01 * g1) / det, (a00 * g1 - a01 * g0) / det
            x -= dx
            y -= dy
            if dx * dx + dy * dy < 1e-24:
                break
        h, h_x, h_y = g.derivatives_at(x, y)[:3]
        inv = 1.0 / math.sqrt(h_x * h_x + h_y * h_y + 1.0)
        nx, ny, nz = -h_x * inv, -h_y * inv, inv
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

    def _pose_lists(self) -> tuple[list, list]:
        """R_world_workpiece rows and p_world_workpiece as Python lists, built once (the
        scalar fast path of ``closest_point``)."""
        cache = self.__dict__.get("_pose_cache")
        if cache is None:
            cache = (np.asarray(self.R_world_workpiece, dtype=float).tolist(),
                     np.asarray(self.p_world_workpiece, dtype=float).tolist())
            object.__setattr__(self, "_pose_cache", cache)
        return cache

    def heightfield(
        self, nrow: int, ncol: int, margin_m: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """Samples for a MuJoCo heightfield over the chord x span rectangle.

        Returns ``(data, size, z_offset)``: ``data`` (nrow, ncol) normalized to [0, 1], rows along
        y and columns along x as MuJoCo expects; ``size`` the hfield ``size`` attribute
        (radius_x, radius_y, elevation_z, base_z) [m]; ``z_offset`` the height of data = 0 in the
        workpiece frame [m] (the geom's z position).
        """
        g = self.geometry
        rx, ry = 0.5 * g.chord_m - margin_m, 0.5 * g.span_m - margin_m
        x = np.linspace(-rx, rx, ncol)
        y = np.linspace(-ry, ry, nrow)
        heights = g.height(x[None, :], y[:, None])
        low, high = float(heights.min()), float(heights.max())
        data = (heights - low) / (high - low)
        base = 0.02  # solid thickness below the lowest point [m]
        return data, np.array([rx, ry, high - low, base]), low
