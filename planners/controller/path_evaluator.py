"""Fast evaluation of an ``ArcLengthPath``'s cubic pieces, for a control loop at >= 1 kHz.

``scipy``'s ``CubicSpline.__call__`` costs a few microseconds per call; the controller needs
P̄, P̄', P̄'' (and the tool axis with its rate) several times per step. This evaluates the same
piecewise polynomials (the spline's own coefficients) with scalar Horner sums in one pass.
Values agree with ``ArcLengthPath`` to rounding (tested).
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
from math import sqrt

import numpy as np

from planners.cartesian_path import ArcLengthPath


@dataclass(frozen=True, slots=True)
class PathSample:
    """P̄ and its derivatives at one scaled arc length s̄ (world frame)."""

    scaled_arc_length: float  # s̄ [s], clipped to [0, duration_s]
    position_world: np.ndarray  # P̄(s̄) [m]
    tangent_world: np.ndarray  # dP̄/ds̄ [m/s], magnitude v_d
    tangent_derivative_world: np.ndarray  # d²P̄/ds̄² [m/s²]


@dataclass(frozen=True, slots=True)
class ToolAxisSample:
    """Desired unit tool z axis (into the surface) and its rate at one s̄ (world frame)."""

    axis_world: np.ndarray  # n_d(s̄), unit [-]
    axis_rate_world: np.ndarray  # dn_d/ds̄ [1/s]


def _pieces(spline) -> list[tuple[float, ...]]:
    """Per knot interval the 12 coefficients (a, b, c, d) x (x, y, z) of a*h³ + b*h² + c*h + d."""
    c = np.asarray(spline.c, dtype=float)  # (4, n_intervals, 3)
    return [tuple(float(v) for v in c[:, i, :].T.ravel()) for i in range(c.shape[1])]


class PathEvaluator:
    """Scalar Horner evaluation of P̄(s̄) (and the tool axis) of one ``ArcLengthPath``."""

    def __init__(self, path: ArcLengthPath) -> None:
        self.path = path
        self._knots = [float(v) for v in path.position_spline.x]
        self._position = _pieces(path.position_spline)
        self._axis = None if path.tool_axis_spline is None else _pieces(path.tool_axis_spline)
        self.duration_s = float(self._knots[-1])
        self.has_tool_axis = self._axis is not None

    def _locate(self, s: float) -> tuple[int, float, float]:
        s = 0.0 if s < 0.0 else (self.duration_s if s > self.duration_s else s)
        i = bisect_right(self._knots, s) - 1
        i = 0 if i < 0 else (len(self._position) - 1 if i >= len(self._position) else i)
        return i, s, s - self._knots[i]

    def sample_floats(self, s: float) -> tuple[float, tuple[float, ...]]:
        """(clipped s̄, (P, P', P'') as 9 floats): the allocation-free core of ``sample``."""
        i, s, h = self._locate(s)
        ax, bx, cx, dx, ay, by, cy, dy, az, bz, cz, dz = self._position[i]
        return s, (
            ((ax * h + bx) * h + cx) * h + dx,
            ((ay * h + by) * h + cy) * h + dy,
            ((az * h + bz) * h + cz) * h + dz,
            (3.0 * ax * h + 2.0 * bx) * h + cx,
            (3.0 * ay * h + 2.0 * by) * h + cy,
            (3.0 * az * h + 2.0 * bz) * h + cz,
            6.0 * ax * h + 2.0 * bx,
            6.0 * ay * h + 2.0 * by,
            6.0 * az * h + 2.0 * bz,
        )

    def sample(self, scaled_arc_length: float) -> PathSample:
        """P̄, P̄', P̄'' at s̄ [s] (clipped to the path), same values as ``ArcLengthPath``."""
        s, v = self.sample_floats(float(scaled_arc_length))
        return PathSample(s, np.array(v[0:3]), np.array(v[3:6]), np.array(v[6:9]))

    def tool_axis(self, scaled_arc_length: float) -> ToolAxisSample:
        """Unit desired tool axis n_d(s̄) and dn_d/ds̄ [1/s]; needs a path with tool axes."""
        if self._axis is None:
            raise ValueError("this path carries no tool axis (build it with tool_axes_world)")
        i, _, h = self._locate(float(scaled_arc_length))
        ax, bx, cx, dx, ay, by, cy, dy, az, bz, cz, dz = self._axis[i]
        a = (((ax * h + bx) * h + cx) * h + dx, ((ay * h + by) * h + cy) * h + dy,
             ((az * h + bz) * h + cz) * h + dz)
        da = ((3.0 * ax * h + 2.0 * bx) * h + cx, (3.0 * ay * h + 2.0 * by) * h + cy,
              (3.0 * az * h + 2.0 * bz) * h + cz)
        norm = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        n = (a[0] / norm, a[1] / norm, a[2] / norm)
        radial = (da[0] * n[0] + da[1] * n[1] + da[2] * n[2])
        # d(a/|a|) = (a' - (a'·n) n) / |a|
        dn = tuple((da[k] - radial * n[k]) / norm for k in range(3))
        return ToolAxisSample(np.array(n), np.array(dn))

    def tool_axis_averaged(self, scaled_arc_length: float, half_width_s: float) -> ToolAxisSample:
        """n_d(s̄) with its rate averaged over s̄ ± ``half_width_s`` [s] (clipped to the path):
        (n_d(s̄ + h) - n_d(s̄ - h)) / 2h made normal to n_d(s̄) [1/s]. The roll feedforward's
        counterpart of ``averaged_path_derivatives`` (converging_path.py): where the path turns
        a corner, dn_d/ds̄ (the surface's curvature along the direction of travel) jumps with the
        direction. ``half_width_s`` <= 0: ``tool_axis``."""
        point = self.tool_axis(scaled_arc_length)
        if half_width_s <= 0.0:
            return point
        lo = max(0.0, scaled_arc_length - half_width_s)
        hi = min(self.duration_s, scaled_arc_length + half_width_s)
        a, b = self.tool_axis_floats(lo), self.tool_axis_floats(hi)
        n = point.axis_world
        inv = 1.0 / (hi - lo)
        rate = np.array(((b[0] - a[0]) * inv, (b[1] - a[1]) * inv, (b[2] - a[2]) * inv))
        return ToolAxisSample(n, rate - float(rate @ n) * n)

    def tool_axis_floats(self, scaled_arc_length: float) -> tuple[float, float, float]:
        """Unit desired tool axis n_d(s̄) as three floats, without its rate (the env's path
        frame, once per step); needs a path with tool axes."""
        if self._axis is None:
            raise ValueError("this path carries no tool axis (build it with tool_axes_world)")
        i, _, h = self._locate(float(scaled_arc_length))
        ax, bx, cx, dx, ay, by, cy, dy, az, bz, cz, dz = self._axis[i]
        x = ((ax * h + bx) * h + cx) * h + dx
        y = ((ay * h + by) * h + cy) * h + dy
        z = ((az * h + bz) * h + cz) * h + dz
        inv = 1.0 / sqrt(x * x + y * y + z * z)
        return x * inv, y * inv, z * inv

    def project_local(
        self, p_world: np.ndarray, scaled_arc_length_hint: float, window_s: float
    ) -> float:
        """s̄ of the closest path point to ``p_world`` within ``hint ± window_s`` (eq. 20).

        Newton on g(s̄) = (P̄(s̄) - p)·P̄'(s̄) = 0 from the hint (the arc length already travelled),
        kept inside the window, so the reference cannot jump to another part of the path.
        Converges in a few Newton steps when the hint is one control step old.
        """
        px, py, pz = float(p_world[0]), float(p_world[1]), float(p_world[2])
        lo = max(0.0, scaled_arc_length_hint - window_s)
        hi = min(self.duration_s, scaled_arc_length_hint + window_s)
        s = min(max(scaled_arc_length_hint, lo), hi)
        for _ in range(12):
            _, v = self.sample_floats(s)
            rx, ry, rz = v[0] - px, v[1] - py, v[2] - pz
            g = rx * v[3] + ry * v[4] + rz * v[5]
            tt = v[3] * v[3] + v[4] * v[4] + v[5] * v[5]
            h = tt + rx * v[6] + ry * v[7] + rz * v[8]
            step = g / h if h > 0.1 * tt else g / tt  # Gauss-Newton where the Hessian is poor
            s_new = min(max(s - step, lo), hi)
            if abs(s_new - s) < 1e-12:
                return s_new
            s = s_new
        return s
