"""The Cartesian path re-parametrized by scaled arc length (docs/paper.md §3-4, Algorithm 1).

A path P̄(s̄) in the world frame [m] whose parameter s̄ = s / v_d [s] is the time at which a tool
moving at the constant speed v_d [m/s] reaches that point, so |dP̄/ds̄| = v_d (eq. 16).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.interpolate import CubicSpline

from planners.errors import PlanningError


@dataclass(frozen=True)
class PathProjection:
    """Closest point of the path to a query point (eq. 20)."""

    scaled_arc_length: float  # s̄_c [s]
    point_world: np.ndarray  # P̄(s̄_c) [m]
    distance_m: float  # |p - P̄(s̄_c)| [m]


class _ScalarTable(NamedTuple):
    s: list  # s̄ of the dense samples [s]
    points: list  # P̄ at the samples [m]
    chords: list  # differences of consecutive points [m]
    inv_len2: list  # 1 / |chord|^2 [1/m^2]
    tangents: list  # unit tangents
    axes: list | None  # desired tool axes


@dataclass(frozen=True)
class ArcLengthPath:
    """P̄(s̄): a cubic spline in the scaled arc length s̄ ∈ [0, duration_s] (eq. 16).

    ``tool_axis`` (optional) is a spline of the desired tool z axis (unit, into the surface) in
    the same parameter, for controllers that also hold the tool on the surface normal.
    """

    position_spline: CubicSpline  # s̄ [s] -> xyz [m]
    speed_mps: float  # v_d
    length_m: float  # total arc length s_end
    tool_axis_spline: CubicSpline | None = None

    @classmethod
    def from_points(
        cls,
        points_world: np.ndarray,
        speed_mps: float,
        n_segments: int | None = None,
        tool_axes_world: np.ndarray | None = None,
    ) -> ArcLengthPath:
        """Algorithm 1: spline σ(φ) through ``points_world`` (M, 3), arc length s(φ) (eqs. 17-18),
        ``n_segments`` equal arc-length pieces (default 4 (M - 1)), re-interpolated in s̄ = s / v_d.

        ``tool_axes_world`` (M, 3), optional: desired tool z axis at each input point.
        """
        points = np.asarray(points_world, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 2:
            raise PlanningError(f"path points must have shape (M >= 2, 3), got {points.shape}")
        if not np.all(np.isfinite(points)):
            raise PlanningError("path points contain non-finite values")
        if not (np.isfinite(speed_mps) and speed_mps > 0.0):
            raise PlanningError(f"path speed must be positive and finite, got {speed_mps}")
        chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
        if np.any(chords <= 1e-9):
            i = int(np.flatnonzero(chords <= 1e-9)[0])
            raise PlanningError(f"path points {i} and {i + 1} coincide")
        # Monotone parameter φ: the cumulative chord length.
        phi = np.concatenate([[0.0], np.cumsum(chords)])
        sigma = CubicSpline(phi, points, bc_type="not-a-knot" if len(phi) > 3 else "natural")
        dsigma = sigma.derivative()
        # s(φ) = ∫ |σ'(φ)| dφ (eqs. 17-18): Gauss-Legendre on each knot interval.
        nodes, weights = np.polynomial.legendre.leggauss(8)
        half = 0.5 * np.diff(phi)
        mid = 0.5 * (phi[1:] + phi[:-1])
        phi_q = mid[:, None] + half[:, None] * nodes[None, :]
        speed_q = np.linalg.norm(dsigma(phi_q.ravel()), axis=1).reshape(phi_q.shape)
        s_knots = np.concatenate([[0.0], np.cumsum(half * (speed_q @ weights))])
        length = float(s_knots[-1])
        # Equal arc-length samples s_0 .. s_m'; invert s(φ) by interpolation + Newton on |σ'|.
        m = 4 * (len(points) - 1) if n_segments is None else int(n_segments)
        if m < 2:
            raise PlanningError(f"n_segments must be >= 2, got {m}")
        s_target = np.linspace(0.0, length, m + 1)
        phi_m = np.interp(s_target, s_knots, phi)
        for _ in range(6):
            err = _arc_length_between(dsigma, phi, s_knots, phi_m, nodes, weights) - s_target
            phi_m = np.clip(phi_m - err / np.linalg.norm(dsigma(phi_m), axis=1), phi[0], phi[-1])
        s_bar = s_target / speed_mps  # eq. 16: scaled arc length
        position = CubicSpline(s_bar, sigma(phi_m))
        axis_spline = None
        if tool_axes_world is not None:
            axes = np.asarray(tool_axes_world, dtype=float)
            if axes.shape != points.shape:
                raise PlanningError(
                    f"tool_axes_world must have shape {points.shape}, got {axes.shape}")
            axes = axes / np.linalg.norm(axes, axis=1, keepdims=True)
            axis_phi = CubicSpline(phi, axes)
            axis_spline = CubicSpline(s_bar, axis_phi(phi_m))
        return cls(position, float(speed_mps), length, axis_spline)

    @property
    def duration_s(self) -> float:
        """Scaled arc length of the path end, s̄_end = s_end / v_d [s]."""
        return float(self.position_spline.x[-1])

    def position(self, scaled_arc_length: np.ndarray | float) -> np.ndarray:
        """P̄(s̄) [m], (..., 3); s̄ is clipped to [0, duration_s]."""
        return self.position_spline(self._clip(scaled_arc_length))

    def tangent(self, scaled_arc_length: np.ndarray | float) -> np.ndarray:
        """dP̄/ds̄ [m/s], (..., 3): the desired velocity, of magnitude v_d."""
        return self.position_spline(self._clip(scaled_arc_length), 1)

    def tangent_derivative(self, scaled_arc_length: np.ndarray | float) -> np.ndarray:
        """d²P̄/ds̄² [m/s²], (..., 3)."""
        return self.position_spline(self._clip(scaled_arc_length), 2)

    def unit_tangent(self, scaled_arc_length: np.ndarray | float) -> np.ndarray:
        t = self.tangent(scaled_arc_length)
        return t / np.linalg.norm(t, axis=-1, keepdims=True)

    def tool_axis(self, scaled_arc_length: np.ndarray | float) -> np.ndarray:
        """Desired unit tool z axis (into the surface) at s̄; needs ``tool_axes_world``."""
        if self.tool_axis_spline is None:
            raise ValueError("this path carries no tool axis (build it with tool_axes_world)")
        a = self.tool_axis_spline(self._clip(scaled_arc_length))
        return a / np.linalg.norm(a, axis=-1, keepdims=True)

    def project(
        self,
        p_world: np.ndarray,
        scaled_arc_length_hint: float | None = None,
        window_s: float | None = None,
    ) -> PathProjection:
        """Closest path point to ``p_world`` (eq. 20).

        The search is limited to ``[hint - window_s, hint + window_s]`` (default: 0.05 m of arc
        length) around ``scaled_arc_length_hint``, the arc length already travelled, so that a
        path passing near itself cannot make the reference jump. Without a hint the whole path
        is searched. The path is tabulated at 0.5 mm; the nearest chord's foot point is
        corrected for the tangent's turning (``_refined``), leaving the chord's sagitta
        (< 1 µm for radii of curvature > 3 cm) as the error.
        """
        p = np.asarray(p_world, dtype=float)
        n = len(self._table()[0])
        if scaled_arc_length_hint is None:
            return self._project_between(p, 0, n - 1)
        w = 0.05 / self.speed_mps if window_s is None else float(window_s)
        return self._project_near(p, float(scaled_arc_length_hint), w)

    def frame_at(self, scaled_arc_length: float) -> tuple[np.ndarray, np.ndarray | None]:
        """Unit tangent and desired tool axis at s̄, from the dense table (linear
        interpolation at 0.5 mm: direction error < 1e-6 rad for curvatures below 10 1/m).
        The axis is None when the path carries none. Faster than ``unit_tangent``."""
        table = self._scalar_table()
        s_table, tangents, axes = table.s, table.tangents, table.axes
        u = min(max(scaled_arc_length / s_table[1], 0.0), len(s_table) - 1.000001)
        i = int(u)
        f = u - i
        (ax, ay, az), (bx, by, bz) = tangents[i], tangents[i + 1]
        tx, ty, tz = ax + f * (bx - ax), ay + f * (by - ay), az + f * (bz - az)
        inv = 1.0 / math.sqrt(tx * tx + ty * ty + tz * tz)
        tangent = np.array([tx * inv, ty * inv, tz * inv])
        if axes is None:
            return tangent, None
        (ax, ay, az), (bx, by, bz) = axes[i], axes[i + 1]
        tx, ty, tz = ax + f * (bx - ax), ay + f * (by - ay), az + f * (bz - az)
        inv = 1.0 / math.sqrt(tx * tx + ty * ty + tz * tz)
        return tangent, np.array([tx * inv, ty * inv, tz * inv])

    def _project_near(self, p: np.ndarray, s_hint: float, window_s: float) -> PathProjection:
        """Projection by walking the table's chords from the hint while the distance drops,
        at most ``window_s`` either way (plain floats: a few chords per call)."""
        table = self._scalar_table()
        s_table, points, chords, inv_len2 = table.s, table.points, table.chords, table.inv_len2
        last = len(s_table) - 2
        step = s_table[1]
        px, py, pz = p.tolist()

        def chord_distance(j: int) -> tuple[float, float]:
            (ax, ay, az), (dx, dy, dz) = points[j], chords[j]
            t = ((px - ax) * dx + (py - ay) * dy + (pz - az) * dz) * inv_len2[j]
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            ex, ey, ez = ax + t * dx - px, ay + t * dy - py, az + t * dz - pz
            return ex * ex + ey * ey + ez * ez, t

        i = min(max(int(s_hint / step), 0), last)
        reach = max(1, int(window_s / step))
        best_d2, best_t = chord_distance(i)
        best = i
        for direction in (1, -1):
            j = i + direction
            while 0 <= j <= last and abs(j - i) <= reach:
                d2, t = chord_distance(j)
                if d2 >= best_d2:
                    break
                best, best_d2, best_t = j, d2, t
                j += direction
        return self._refined(p, best, best_t)

    def _refined(self, p: np.ndarray, j: int, t: float) -> PathProjection:
        """Foot point on chord ``j`` at parameter ``t``, corrected for the turning of the
        tangent along the chord: one Newton step on (p - P(t)) . T(t) = 0 with P and T
        interpolated linearly. Without it the chord foot is off by ~ d kappa h / 2 for a point
        at distance d (8 µm at d = 4 mm, kappa = 9 1/m); with it, by O(d kappa^2 h^2)."""
        table = self._scalar_table()
        px, py, pz = p.tolist()
        last = len(table.chords) - 1
        for _ in range(3):  # the corrected foot may lie on a neighbouring chord
            (ax, ay, az), (dx, dy, dz) = table.points[j], table.chords[j]
            (ux, uy, uz), (vx, vy, vz) = table.tangents[j], table.tangents[j + 1]
            wx, wy, wz = vx - ux, vy - uy, vz - uz
            rx, ry, rz = px - ax - t * dx, py - ay - t * dy, pz - az - t * dz
            tx, ty, tz = ux + t * wx, uy + t * wy, uz + t * wz
            f = rx * tx + ry * ty + rz * tz
            df = (rx * wx + ry * wy + rz * wz) - (dx * tx + dy * ty + dz * tz)
            if df >= 0.0:
                break
            t_new = t - f / df
            if t_new > 1.0 and j < last:
                j, t = j + 1, 0.0
            elif t_new < 0.0 and j > 0:
                j, t = j - 1, 1.0
            else:
                t = min(1.0, max(0.0, t_new))
                break
        fx, fy, fz = ax + t * dx, ay + t * dy, az + t * dz
        ex, ey, ez = px - fx, py - fy, pz - fz
        s = table.s[j] + t * (table.s[j + 1] - table.s[j])
        return PathProjection(s, np.array([fx, fy, fz]), math.sqrt(ex * ex + ey * ey + ez * ez))

    def _scalar_table(self) -> _ScalarTable:
        """The dense table as Python lists, for the scalar fast paths."""
        cache = self.__dict__.get("_scalar_cache")
        if cache is None:
            s, points, tangents, axes = self._table()
            chords, inv_len2 = self._chords()
            cache = _ScalarTable(s.tolist(), points.tolist(), chords.tolist(), inv_len2.tolist(),
                                 tangents.tolist(), None if axes is None else axes.tolist())
            object.__setattr__(self, "_scalar_cache", cache)
        return cache

    def _project_between(self, p: np.ndarray, lo: int, hi: int) -> PathProjection:
        """Exact projection of ``p`` on the chords of the table between indices lo and hi."""
        s_table, p_table = self._table()[:2]
        chords, inv_len2 = self._chords()
        seg_a = p_table[lo:hi]
        seg_d = chords[lo:hi]
        t = ((p - seg_a) * seg_d).sum(axis=1) * inv_len2[lo:hi]
        np.clip(t, 0.0, 1.0, out=t)
        foot = seg_a + t[:, None] * seg_d
        diff = foot - p
        d2 = (diff * diff).sum(axis=1)
        k = int(d2.argmin())
        return self._refined(p, lo + k, float(t[k]))

    def _chords(self) -> tuple[np.ndarray, np.ndarray]:
        cache = self.__dict__.get("_chord_cache")
        if cache is None:
            chords = np.diff(self._table()[1], axis=0)
            cache = (chords, 1.0 / (chords * chords).sum(axis=1))
            object.__setattr__(self, "_chord_cache", cache)
        return cache

    def _table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """Dense samples (s̄, P̄(s̄), unit tangent, tool axis) at about 0.5 mm of arc length,
        built on first use."""
        table = self.__dict__.get("_table_cache")
        if table is None:
            n = max(2, int(np.ceil(self.length_m / 0.0005)) + 1)
            s = np.linspace(0.0, self.duration_s, n)
            axes = None if self.tool_axis_spline is None else self.tool_axis(s)
            table = (s, self.position_spline(s), self.unit_tangent(s), axes)
            object.__setattr__(self, "_table_cache", table)
        return table

    def _clip(self, s: np.ndarray | float) -> np.ndarray:
        return np.clip(s, 0.0, self.duration_s)


def _arc_length_between(dsigma, phi_knots, s_knots, phi_query, nodes, weights) -> np.ndarray:
    """s(φ) at ``phi_query``: knot arc length plus Gauss-Legendre from the knot below."""
    idx = np.clip(np.searchsorted(phi_knots, phi_query, side="right") - 1, 0, len(phi_knots) - 2)
    a = phi_knots[idx]
    half = 0.5 * (phi_query - a)
    mid = a + half
    pts = mid[:, None] + half[:, None] * nodes[None, :]
    speed = np.linalg.norm(dsigma(pts.ravel()), axis=1).reshape(pts.shape)
    return s_knots[idx] + half * (speed @ weights)
