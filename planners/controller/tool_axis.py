"""Holding the tool axis on the surface normal: the third rotational DOF (beyond the paper).

Eq. 30 turns only the direction of travel (the tool Y axis, two angles). Its rotation about Y
itself, which decides where the tool Z axis points, is left free: when the surface normal turns
about the path tangent (a path across a cylinder, a blade's twist) the tool tilts off the normal.
This module closes that DOF with a PI law on the roll error about the tool Y axis plus the
feedforward rate of the desired axis:

    ω_y = ω_y,ff + k_p φ + k_i ∫ φ dt,   φ = atan2(x·n_d, z·n_d)

(x, y, z the tool axes in the world, n_d the desired tool axis). A rotation φ about y takes z to
z cos φ + x sin φ, i.e. onto n_d projected on the tool's x-z plane. The Y component of eq. 30's
ω_b is replaced by ω_y; its components normal to Y, which steer the direction of travel, stay.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import atan2, sqrt

import numpy as np


@dataclass(frozen=True, slots=True)
class ToolAxisReference:
    """The desired tool frame's roll about the direction of travel."""

    roll_error: float  # φ: rotation about tool y taking tool z toward n_d [rad]
    roll_rate_feedforward: float  # ω_d·y_d, the desired frame's rate about y_d [rad/s]


def tool_axis_roll_error(R_world_tool: np.ndarray, axis_desired_world: np.ndarray) -> float:
    """φ = atan2(x·n_d, z·n_d) [rad]: roll about tool y from the tool z axis to n_d."""
    R = np.asarray(R_world_tool)
    n = np.asarray(axis_desired_world, dtype=float)
    return atan2(float(R[:, 0] @ n), float(R[:, 2] @ n))


def desired_roll_rate(
    tangent_world: np.ndarray,
    tangent_derivative_world: np.ndarray,
    axis_world: np.ndarray,
    axis_rate_world: np.ndarray,
    scaled_arc_length_rate: float,
) -> float:
    """ω_d·y_d [rad/s]: the rate about the path tangent of the desired frame
    (y_d = P̄'/|P̄'|, z_d = n_d projected normal to y_d, x_d = y_d × z_d) moving at ds̄/dt.

    ω_d·y_d = ż_d·x_d = (ṅ_d·x_d - (n_d·y_d)(ẏ_d·x_d)) / |n_d - (n_d·y_d) y_d|,
    ẏ_d·x_d = P̄''·x_d / |P̄'|, and ṅ_d = dn_d/ds̄ · ds̄/dt.
    """
    tx, ty, tz = _floats3(tangent_world)
    nx, ny, nz = _floats3(axis_world)
    t_norm = sqrt(tx * tx + ty * ty + tz * tz)
    tx, ty, tz = tx / t_norm, ty / t_norm, tz / t_norm  # y_d
    n_y = nx * tx + ny * ty + nz * tz
    px, py, pz = nx - n_y * tx, ny - n_y * ty, nz - n_y * tz  # n_perp
    p_norm = sqrt(px * px + py * py + pz * pz)
    # x_d = y_d × z_d, z_d = n_perp / |n_perp|
    xx = (ty * pz - tz * py) / p_norm
    xy = (tz * px - tx * pz) / p_norm
    xz = (tx * py - ty * px) / p_norm
    ax, ay, az = _floats3(tangent_derivative_world)
    dx, dy, dz = _floats3(axis_rate_world)
    dy_x = (ax * xx + ay * xy + az * xz) / t_norm
    dn_x = dx * xx + dy * xy + dz * xz
    return scaled_arc_length_rate * (dn_x - n_y * dy_x) / p_norm


class ToolAxisHold:
    """PI + feedforward on the roll about tool y (module docstring)."""

    def __init__(self, k_p: float, k_i: float, integral_limit: float) -> None:
        self.k_p = float(k_p)  # [1/s]
        self.k_i = float(k_i)  # [1/s²]
        self.integral_limit = float(integral_limit)  # [rad s]
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0  # ∫ φ dt [rad s]

    def update(self, reference: ToolAxisReference, dt: float) -> float:
        """ω_y [rad/s], the commanded rate about the tool y axis."""
        lim = self.integral_limit
        self.integral = min(max(self.integral + reference.roll_error * dt, -lim), lim)
        return (reference.roll_rate_feedforward + self.k_p * reference.roll_error
                + self.k_i * self.integral)


def replace_roll_rate(
    omega_world: np.ndarray, y_world: np.ndarray, roll_rate: float
) -> np.ndarray:
    """ω with its component along the unit tool y axis set to ``roll_rate`` [rad/s] (world)."""
    w = np.asarray(omega_world, dtype=float)
    y = np.asarray(y_world, dtype=float)
    return w + (roll_rate - float(w @ y)) * y


def _floats3(v: np.ndarray) -> list[float]:
    return np.asarray(v, dtype=float).tolist()
