"""Velocity-direction kinematics and the orientation law (docs/paper.md §5-6, eqs. 24-31).

The tool's commanded velocity is v_d along its Y axis (eq. 32), so the direction of travel is the
tool Y axis, described by two spherical angles in the world (base) frame (eq. 24):
d = (sin ψ cos θ, sin ψ sin θ, cos ψ), θ̇ = u_1, ψ̇ = u_2. The model is singular for a vertical
direction (sin ψ = 0); surface-finishing paths run across the surface, far from it.

Feedforward ε_j (eqs. 27-28), derived for this project's s̄ = s / v_d [s]: the tool moves along
the converging path Q at speed v_d, so its parameter advances at ds̄/dt = v_d / |Q'(s̄)| (= 1 on
the nominal path, where |P̄'| = v_d), and ε_j = (∂angle_j/∂t)·Q''·(v_d / |t|). The paper's
literal ds̄/dt = v_d would make ε_j a factor v_d [m/s] too small for this parametrization;
``tests/test_controller_orientation.py`` shows the errors stay zero on the nominal path with this
choice.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import atan2, cos, floor, isfinite, pi, sin, sqrt

import numpy as np

_MIN_HORIZONTAL = 1e-9  # floor on d_xy / |t|: the model's own singularity at a vertical tangent


@dataclass(frozen=True, slots=True)
class DirectionAngles:
    """Spherical angles of a direction in the world frame (eqs. 25-26) [rad]."""

    theta: float  # azimuth atan2(v_y, v_x), (-π, π]
    psi: float  # polar angle from world +z, atan2(√(v_x² + v_y²), v_z), [0, π]


@dataclass(frozen=True, slots=True)
class OrientationFeedforward:
    """ε_1, ε_2 (eqs. 27-28): rates of θ_d, ψ_d along the converging path at v_d [rad/s]."""

    eps_1: float
    eps_2: float


@dataclass(frozen=True, slots=True)
class OrientationInput:
    """Pseudo-inputs of eq. 24 from the law eq. 29 [rad/s], with the errors they act on [rad]."""

    u_1: float
    u_2: float
    e_1: float  # θ - θ_d, wrapped to (-π, π]
    e_2: float  # ψ - ψ_d


def velocity_direction_angles(v_world: np.ndarray) -> DirectionAngles:
    """θ = atan2(v_y, v_x), ψ = atan2(√(v_x² + v_y²), v_z) of a world vector (eqs. 25-26)."""
    vx, vy, vz = _floats3(v_world, "v_world")
    return DirectionAngles(atan2(vy, vx), atan2(sqrt(vx * vx + vy * vy), vz))


def direction_from_angles(theta: float, psi: float) -> np.ndarray:
    """Unit direction (sin ψ cos θ, sin ψ sin θ, cos ψ) of eq. 24 (world frame)."""
    return np.array((sin(psi) * cos(theta), sin(psi) * sin(theta), cos(psi)))


def wrap_angle(a: float) -> float:
    """Angle wrapped to (-π, π] [rad]."""
    if -pi < a <= pi:
        return a
    r = a - 2.0 * pi * floor((a + pi) / (2.0 * pi))
    return pi if r <= -pi else r


def orientation_feedforward(
    tangent_world: np.ndarray, curvature_world: np.ndarray, speed_mps: float
) -> OrientationFeedforward:
    """ε_1, ε_2 [rad/s] (eqs. 27-28) from t = Q'(s̄_c) [m/s] and Q''(s̄_c) [m/s²].

    ε_1 = r (t_x Q''_y - t_y Q''_x) / d_xy²,
    ε_2 = r (t_z (t_x Q''_x + t_y Q''_y) - d_xy² Q''_z) / (d_xy |t|²),
    with r = ds̄/dt = v_d / |t| (module docstring) and d_xy = √(t_x² + t_y²).
    """
    tx, ty, tz = _floats3(tangent_world, "tangent_world")
    ax, ay, az = _floats3(curvature_world, "curvature_world")
    if not (isfinite(speed_mps) and speed_mps >= 0.0):
        raise ValueError(f"speed_mps must be finite and >= 0, got {speed_mps}")
    dxy2 = tx * tx + ty * ty
    t2 = dxy2 + tz * tz
    if t2 <= 0.0:
        raise ValueError("the converging path tangent is zero")
    dxy2 = max(dxy2, _MIN_HORIZONTAL * _MIN_HORIZONTAL * t2)
    dxy = sqrt(dxy2)
    rate = speed_mps / sqrt(t2)
    eps_1 = rate * (tx * ay - ty * ax) / dxy2
    eps_2 = rate * (tz * (tx * ax + ty * ay) - dxy2 * az) / (dxy * t2)
    return OrientationFeedforward(eps_1, eps_2)


class OrientationPID:
    """Feedback linearization + PID on the direction angles (eq. 29), j = 1, 2:

    u_j = ε_j - k_pj e_j - k_dj ė_j - k_ij ∫ e_j dt.

    ė_j is the backward difference of the measured error (zero on the first call after
    ``reset``); the integral is clamped to ±``integral_limit`` [rad s] (anti-windup).
    """

    def __init__(
        self,
        k_p: tuple[float, float],
        k_d: tuple[float, float],
        k_i: tuple[float, float],
        integral_limit: float,
    ) -> None:
        self.k_p1, self.k_p2 = (float(k) for k in k_p)
        self.k_d1, self.k_d2 = (float(k) for k in k_d)
        self.k_i1, self.k_i2 = (float(k) for k in k_i)
        self.integral_limit = float(integral_limit)
        self.reset()

    def reset(self) -> None:
        """Zero the integrals and forget the previous error."""
        self.integral_1 = 0.0  # ∫ e_1 dt [rad s]
        self.integral_2 = 0.0
        self._previous: tuple[float, float] | None = None

    def update(
        self, angles: DirectionAngles, desired: DirectionAngles,
        feedforward: OrientationFeedforward, dt: float,
    ) -> OrientationInput:
        """u = (u_1, u_2) [rad/s] for the current and desired angles; ``dt`` [s] since last call."""
        e_1 = wrap_angle(angles.theta - desired.theta)
        e_2 = angles.psi - desired.psi
        if self._previous is None:
            de_1 = de_2 = 0.0
        else:
            de_1 = wrap_angle(e_1 - self._previous[0]) / dt
            de_2 = (e_2 - self._previous[1]) / dt
        self._previous = (e_1, e_2)
        lim = self.integral_limit
        self.integral_1 = min(max(self.integral_1 + e_1 * dt, -lim), lim)
        self.integral_2 = min(max(self.integral_2 + e_2 * dt, -lim), lim)
        u_1 = feedforward.eps_1 - self.k_p1 * e_1 - self.k_d1 * de_1 - self.k_i1 * self.integral_1
        u_2 = feedforward.eps_2 - self.k_p2 * e_2 - self.k_d2 * de_2 - self.k_i2 * self.integral_2
        return OrientationInput(u_1, u_2, e_1, e_2)


def base_angular_velocity(u_1: float, u_2: float, theta: float) -> np.ndarray:
    """ω_b = (-u_2 sin θ, u_2 cos θ, u_1) [rad/s] (eq. 30): turns the direction of eq. 24 at
    θ̇ = u_1, ψ̇ = u_2 (ω_b × d = u_1 ∂d/∂θ + u_2 ∂d/∂ψ)."""
    return np.array((-u_2 * sin(theta), u_2 * cos(theta), u_1))


def tool_angular_velocity(R_world_tool: np.ndarray, omega_world: np.ndarray) -> np.ndarray:
    """ω_ee = R_ee ŵ w_θ [rad/s] in the tool frame (eq. 31), R_ee = R_tool_world = R_world_toolᵀ.

    The paper writes ω_b as the axis-angle rate ŵ w_θ (ŵ = ω_b / |ω_b|, w_θ = |ω_b|); their
    product is ω_b itself, so the frame change is applied to ω_b directly (no division, and
    no special case at ω_b = 0).
    """
    return np.asarray(R_world_tool).T @ np.asarray(omega_world, dtype=float)


def _floats3(v: np.ndarray, name: str) -> tuple[float, float, float]:
    x, y, z = np.asarray(v, dtype=float).tolist()
    if not (isfinite(x) and isfinite(y) and isfinite(z)):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return x, y, z
