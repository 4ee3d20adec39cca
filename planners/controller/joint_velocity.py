"""Joint-velocity synthesis q̇_d = J_t⁻¹ V (docs/paper.md §6, eqs. 32 and 34).

J_t is the 6x6 TCP Jacobian in the tool frame (Pinocchio ``LOCAL``), rows ordered [v; ω] as
Pinocchio does (the paper writes [ω; v]). The tool twist of eq. 34 is
V = Σ_m V_m + (I - Σ_m) V_f with V_m = (0, v_d, 0; ω_ee) and V_f = (0, 0, v_f; 0): velocity v_d
along tool Y, v_f along tool Z, none along tool X, and the commanded angular velocity.

Damped least squares near singularities. With J = U diag(σ) Vᵀ,
q̇ = Σ_i σ_i / (σ_i² + λ²) v_i u_iᵀ V, i.e. Jᵀ (J Jᵀ + λ² I)⁻¹ V, and

    λ² = 0                               if σ_min >= σ_0,
    λ² = λ_max² (1 - (σ_min / σ_0)²)     otherwise

(Nakamura & Hanafusa; Maciejewski & Klein): the exact inverse away from singularities, bounded
joint rates |q̇| <= |V| / (2 λ) at one. σ are in the Jacobian's mixed units (m/rad for rows v,
1 for rows ω); σ_0 = 0.05 is well below the smallest singular value the UR10 has across the
polishing workspace in front of it (about 0.3) and is reached only close to the wrist (q_5 = 0),
elbow (q_3 = 0) and shoulder singularities; λ_max = 0.05 then bounds |q̇| <= 10 |V|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack


@dataclass(frozen=True, slots=True)
class JointVelocitySolution:
    """q̇_d and how it was obtained."""

    joint_velocity: np.ndarray  # q̇_d (6,) [rad/s], after limit scaling
    sigma_min: float  # smallest singular value of J_t
    damping: float  # λ used [same units as σ]
    velocity_scale: float  # factor <= 1 applied to respect the joint velocity limits


def tool_twist(omega_tool: np.ndarray, speed_mps: float, normal_velocity_mps: float) -> np.ndarray:
    """V = Σ_m V_m + (I - Σ_m) V_f (eq. 34) in Pinocchio order [v; ω], tool frame.

    v = (0, v_d, v_f) [m/s], ω = ω_ee [rad/s] (eq. 32).
    """
    w = np.asarray(omega_tool, dtype=float)
    return np.array((0.0, speed_mps, normal_velocity_mps, w[0], w[1], w[2]))


def damping_for(sigma_min: float, sigma_threshold: float, damping_max: float) -> float:
    """λ [σ units]: zero above ``sigma_threshold``, rising to ``damping_max`` at σ_min = 0."""
    if sigma_min >= sigma_threshold:
        return 0.0
    r = sigma_min / sigma_threshold
    return damping_max * float(np.sqrt(1.0 - r * r))


def damped_inverse_solve(
    jacobian: np.ndarray, twist: np.ndarray, sigma_threshold: float, damping_max: float
) -> tuple[np.ndarray, float, float]:
    """(q̇, σ_min, λ): q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ V through one SVD (module docstring)."""
    u, s, vt, info = lapack.dgesdd(jacobian)
    if info != 0:
        raise np.linalg.LinAlgError(f"SVD of the Jacobian failed (LAPACK info {info})")
    sigma_min = float(s[-1])
    lam = damping_for(sigma_min, sigma_threshold, damping_max)
    gain = s / (s * s + lam * lam) if lam > 0.0 else 1.0 / s
    return vt.T @ (gain * (u.T @ twist)), sigma_min, lam


def scale_to_limits(joint_velocity: np.ndarray, limits: np.ndarray) -> tuple[np.ndarray, float]:
    """(q̇ scaled by one factor so every |q̇_i| <= limit_i, factor): keeps the task direction."""
    ratio = float((np.abs(joint_velocity) / limits).max())
    if ratio <= 1.0:
        return joint_velocity, 1.0
    return joint_velocity / ratio, 1.0 / ratio


def joint_velocity_command(
    jacobian_tool: np.ndarray,
    twist_tool: np.ndarray,
    velocity_limits: np.ndarray,
    sigma_threshold: float,
    damping_max: float,
) -> JointVelocitySolution:
    """q̇_d = J_t⁻¹ V (eq. 32), damped near singularities, scaled into the velocity limits."""
    qd, sigma_min, lam = damped_inverse_solve(
        jacobian_tool, twist_tool, sigma_threshold, damping_max)
    qd, scale = scale_to_limits(qd, velocity_limits)
    return JointVelocitySolution(qd, sigma_min, lam, scale)
