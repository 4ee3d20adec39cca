"""The Cartesian path re-parametrized by scaled arc length (docs/paper.md §3-4, Algorithm 1).

A path P̄(s̄) in the world frame [m] whose parameter s̄ = s / v_d [s] is the time at which a tool
moving at the constant speed v_d [m/s] reaches that point, so |dP̄/ds̄| = v_d (eq. 16).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np
from scipy.interpolate import CubicSpline

from planners.errors import PlanningError

_GAUSS_NODES = 8  # Gauss-Legendre nodes per knot interval of the arc-length integrals


@dataclass(frozen=True)
class PathProjection:
    """Closest point of the path to a query point (eq. 20)."""

    scaled_arc_length: float  # s̄_c [s]
    point_world: np.ndarray  # P̄(s̄_c) [m]
    distance_m: float  # |p - P̄(s̄_c)| [m]


class _Table(NamedTuple):
    """The path sampled at about 0.5 mm of arc length (``ArcLengthPath.project``)."""

    s: np.ndarray  # s̄ of the samples [s]
    points: np.ndarray  # P̄ at the samples [m]
    chords: np.ndarray  # differences of consecutive points [m]
    inv_len2: np.ndarray  # 1 / |chord|^2 [1/m^2]
    tangents: np.ndarray  # unit tangents


class _ScalarTable(NamedTuple):
    """``_Table`` as Python lists, for plain-float arithmetic."""

    s: list
    points: list
    chords: list
    tangents: list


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
        nodes, weights = np.polynomial.legendre.leggauss(_GAUSS_NODES)
        s_knots = np.concatenate([[0.0], np.cumsum(piece_arc_lengths(sigma))])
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

    def project(self, p_world: np.ndarray) -> PathProjection:
        """Closest point of the whole path to ``p_world`` (eq. 20 without a hint).

        The start of tracking (and a check for tests and the planner): the controllers and the
        env track with ``planners.controller.converging_path.project_onto_path``, which searches
        a window around the arc length already travelled and starts from this at reset. The
        path is tabulated at 0.5 mm; the nearest chord's foot point is corrected for the
        tangent's turning (``_refined``), leaving the chord's sagitta (< 1 µm for radii of
        curvature > 3 cm) as the error.
        """
        p = np.asarray(p_world, dtype=float)
        return self._project_between(p, 0, len(self._table.s) - 1)

    def _refined(self, p: np.ndarray, j: int, t: float) -> PathProjection:
        """Foot point on chord ``j`` at parameter ``t``, corrected for the turning of the
        tangent along the chord: one Newton step on (p - P(t)) . T(t) = 0 with P and T
        interpolated linearly. Without it the chord foot is off by ~ d kappa h / 2 for a point
        at distance d (8 µm at d = 4 mm, kappa = 9 1/m); with it, by O(d kappa^2 h^2)."""
        table = self._scalar_table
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

    @cached_property
    def _scalar_table(self) -> _ScalarTable:
        """The dense table as Python lists, for the scalar ``_refined`` (built on first use;
        ``cached_property`` stores it in the instance ``__dict__``, which a frozen dataclass
        still has, so the path's fields stay immutable)."""
        table = self._table
        return _ScalarTable(table.s.tolist(), table.points.tolist(), table.chords.tolist(),
                            table.tangents.tolist())

    def _project_between(self, p: np.ndarray, lo: int, hi: int) -> PathProjection:
        """Exact projection of ``p`` on the chords of the table between indices lo and hi."""
        table = self._table
        seg_a = table.points[lo:hi]
        seg_d = table.chords[lo:hi]
        t = ((p - seg_a) * seg_d).sum(axis=1) * table.inv_len2[lo:hi]
        np.clip(t, 0.0, 1.0, out=t)
        foot = seg_a + t[:, None] * seg_d
        diff = foot - p
        d2 = (diff * diff).sum(axis=1)
        k = int(d2.argmin())
        return self._refined(p, lo + k, float(t[k]))

    @cached_property
    def _table(self) -> _Table:
        """Dense samples (s̄, P̄(s̄), unit tangent) at about 0.5 mm of arc length with their
        chords, built on first use."""
        n = max(2, int(np.ceil(self.length_m / 0.0005)) + 1)
        s = np.linspace(0.0, self.duration_s, n)
        points = self.position_spline(s)
        chords = np.diff(points, axis=0)
        return _Table(s, points, chords, 1.0 / (chords * chords).sum(axis=1),
                      self.unit_tangent(s))

    def _clip(self, s: np.ndarray | float) -> np.ndarray:
        return np.clip(s, 0.0, self.duration_s)


def piece_arc_lengths(spline: CubicSpline) -> np.ndarray:
    """Arc length [m] of each piece of a spline in space (eqs. 17-18 between consecutive
    knots): ``_GAUSS_NODES``-point Gauss-Legendre of |σ'(φ)| on each knot interval."""
    nodes, weights = np.polynomial.legendre.leggauss(_GAUSS_NODES)
    half = 0.5 * np.diff(spline.x)
    mid = 0.5 * (spline.x[1:] + spline.x[:-1])
    phi = mid[:, None] + half[:, None] * nodes[None, :]
    speed = np.linalg.norm(spline(phi.ravel(), 1), axis=1).reshape(phi.shape)
    return half * (speed @ weights)


def _arc_length_between(dsigma, phi_knots, s_knots, phi_query, nodes, weights) -> np.ndarray:
    """s(φ) at ``phi_query``: knot arc length plus Gauss-Legendre from the knot below."""
    idx = np.clip(np.searchsorted(phi_knots, phi_query, side="right") - 1, 0, len(phi_knots) - 2)
    a = phi_knots[idx]
    half = 0.5 * (phi_query - a)
    mid = a + half
    pts = mid[:, None] + half[:, None] * nodes[None, :]
    speed = np.linalg.norm(dsigma(pts.ravel()), axis=1).reshape(pts.shape)
    return s_knots[idx] + half * (speed @ weights)


def rest_end_reversals(points_world: np.ndarray, window_m: float = 0.005) -> slice:
    """The samples of a path from rest to rest without its reversals at the ends [index slice].

    A time-optimal trajectory that starts (ends) at rest may first move backward along its
    path inside the path tolerance (the optimizer's dense samples on a stage whose speed is
    free: ~0.6 mm on a blade raster's first stage) before it moves forward. Algorithm 1 on
    those samples makes a cusp, where the tangent flips and a path follower is sent backward.
    Within the first (last) ``window_m`` [m] of chord length, the forward direction is the chord
    from the end sample to the window's far sample; the slice starts (stops) at the sample
    farthest behind along it, i.e. where the forward motion begins. No reversal: the whole
    path.
    """
    p = np.asarray(points_world, dtype=float)
    chords = np.linalg.norm(np.diff(p, axis=0), axis=1)

    def first_forward(q: np.ndarray, c: np.ndarray) -> int:
        far = int(np.searchsorted(np.cumsum(c), window_m))
        far = min(max(far, 1), len(q) - 1)
        u = q[far] - q[0]
        norm = float(np.linalg.norm(u))
        if norm == 0.0:
            return 0
        behind = (q[: far + 1] - q[0]) @ (u / norm)
        return int(np.argmin(behind)) if behind.min() < 0.0 else 0

    start = first_forward(p, chords)
    stop = len(p) - first_forward(p[::-1], chords[::-1])
    return slice(start, stop)
