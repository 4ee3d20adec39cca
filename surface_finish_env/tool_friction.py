"""Friction of a spinning polishing pad on the part.

A pad spinning at omega about its axis, pressed with N on a contact spot of radius a and moving
at v in the tangent plane, slides everywhere in the spot at v + omega x r. With Coulomb
friction mu and uniform pressure p = N / (pi a^2), the net tangential force is

    F = -mu p ∫ (v + omega x r) / |v + omega x r| dA.

The omega x r part cancels by symmetry; to first order in |v| / (omega a) the remainder is
-mu p v / omega ∫ (1 - cos^2 phi) / r dA = -mu N v / (omega a): viscous, small (0.1 m/s at
1500 rpm and a = 1 cm: 6 % of mu N), never sticking. This is why a spinning tool does not
chatter like a dragged one. We saturate at Coulomb, F = -mu N v / max(omega a, |v|), which is
exact in both limits. The pad also feels the drag torque -(2/3) mu N a about its axis, which
the spindle motor balances and the flange sensor reads.
"""

from __future__ import annotations

import math

import numpy as np

from surface_finish_env.mjcf import ContactParameters


def tool_friction(
    tangential_velocity_world: np.ndarray, normal_force_N: float, contact: ContactParameters
) -> tuple[np.ndarray, float]:
    """Net friction force on the pad [N] (world frame) and the drag torque about the tool
    axis [N m] (about +z_tool, the spindle spinning about +z), for the pad's tangential
    velocity relative to the part [m/s] and the contact normal force [N]."""
    mu = contact.friction_coefficient
    a = contact.contact_spot_radius_m
    omega_a = contact.spindle_speed_rad_s * a
    v = np.asarray(tangential_velocity_world, dtype=float)
    speed = math.sqrt(float(v @ v))
    scale = max(omega_a, speed, 1e-9)
    force = -mu * normal_force_N / scale * v
    torque = -(2.0 / 3.0) * mu * normal_force_N * a if contact.spindle_speed_rad_s > 0 else 0.0
    return force, torque
