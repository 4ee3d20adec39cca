"""Joint-velocity synthesis q̇_d = J_t⁻¹ V (docs/paper.md §6, eqs. 32 and 34).

J_t is the 6x6 TCP Jacobian in the tool frame (Pinocchio ``LOCAL``), rows ordered [v; ω] as
Pinocchio does (the paper writes [ω; v]). The tool twist of eq. 34 is
V = Σ_m V_m + (I - Σ_m) V_f with V_m = (0, v_d, 0; ω_ee) and V_f = (0, 0, v_f; 0): velocity v_d
along tool Y, v_f along tool Z, none along tool X, and the commanded angular velocity
(``tool_twist``). The path-following controller moves along the converging path's secant
instead (``travel_twist``), which is the same twist while the tool Y axis is on it.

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
    heading_scale: float = 1.0  # factor <= 1 on the rate about tool Z (heading_last_...)


def tool_twist(omega_tool: np.ndarray, speed_mps: float, normal_velocity_mps: float) -> np.ndarray:
    """V = Σ_m V_m + (I - Σ_m) V_f (eq. 34) in Pinocchio order [v; ω], tool frame.

    v = (0, v_d, v_f) [m/s], ω = ω_ee [rad/s] (eq. 32).
    """
    w = np.asarray(omega_tool, dtype=float)
    return np.array((0.0, speed_mps, normal_velocity_mps, w[0], w[1], w[2]))


def travel_twist(
    omega_tool: np.ndarray, travel_tool: np.ndarray, speed_mps: float, normal_velocity_mps: float
) -> np.ndarray:
    """V in Pinocchio order [v; ω], tool frame: v = speed · û + (0, 0, v_f), ω = ω_ee.

    û = ``travel_tool`` / |travel_tool|, the direction to move in, in the tool frame (the
    converging path's secant ahead, ``ConvergingPathState.travel_world``). With the tool Y axis
    on û this is eq. 34's (0, v_d, v_f) (``tool_twist``). Beyond the paper: while the tool's
    heading lags the path (a corner sharper than it can turn at v_d), the tool still moves
    along the path instead of along its own Y axis, and the path's own motion along the tool
    axis (û_z, from a tilt or a path that leaves the tool's plane) is fed forward instead of
    being left to the force loop as a disturbance.
    """
    u = np.asarray(travel_tool, dtype=float)
    u = u / np.sqrt(float(u @ u))
    w = np.asarray(omega_tool, dtype=float)
    return np.array((speed_mps * u[0], speed_mps * u[1], speed_mps * u[2] + normal_velocity_mps,
                     w[0], w[1], w[2]))


def damping_for(sigma_min: float, sigma_threshold: float, damping_max: float) -> float:
    """λ [σ units]: zero above ``sigma_threshold``, rising to ``damping_max`` at σ_min = 0."""
    if sigma_min >= sigma_threshold:
        return 0.0
    r = sigma_min / sigma_threshold
    return damping_max * float(np.sqrt(1.0 - r * r))


def damped_inverse_solve(
    jacobian: np.ndarray, twist: np.ndarray, sigma_threshold: float, damping_max: float
) -> tuple[np.ndarray, float, float]:
    """(q̇, σ_min, λ): q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ V through one SVD (module docstring); ``twist``
    (6,) or (6, k): k twists through the same factorization, q̇ then (n, k)."""
    u, s, vt, info = lapack.dgesdd(jacobian)
    if info != 0:
        raise np.linalg.LinAlgError(f"SVD of the Jacobian failed (LAPACK info {info})")
    sigma_min = float(s[-1])
    lam = damping_for(sigma_min, sigma_threshold, damping_max)
    gain = s / (s * s + lam * lam) if lam > 0.0 else 1.0 / s
    if np.ndim(twist) == 2:
        gain = gain[:, None]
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


def heading_last_joint_velocity_command(
    jacobian_tool: np.ndarray,
    twist_tool: np.ndarray,
    velocity_limits: np.ndarray,
    sigma_threshold: float,
    damping_max: float,
) -> JointVelocitySolution:
    """q̇_d = J_t⁻¹ V as ``joint_velocity_command``, but the rate about the tool Z axis (the
    heading) gives way first to the joint velocity limits (beyond the paper).

    V = V_a + V_b with V_b = (0, 0, 0, 0, 0, ω_z): q̇ = q̇_a + α q̇_b, α the largest value in
    [0, 1] with every |q̇_i| <= limit_i, i.e. α = min_i (limit_i - sign(q̇_b,i) q̇_a,i) / |q̇_b,i|;
    only if q̇_a alone exceeds a limit is it scaled as ``scale_to_limits`` does (α = 0).

    Why: a twist at the TCP with only ω_z turns the tool about its own axis through the pad tip;
    it moves neither the pad nor its contact (an axisymmetric pad), only the heading of tool
    X / Y (checked in the env: ±3.2 rad/s about the axis moves the contact force by < 0.05 N).
    Scaling the whole twist instead, the tool slows down wherever the path turns faster than the
    wrist (3.2 rad/s on the UR10, while v_d κ reaches 6.5 rad/s on the dome's weave at 0.26 m/s
    and more at a corner): the speed error of the finishing pass. ``velocity_scale`` is the
    factor applied to V_a; ``heading_scale`` is α.
    """
    twists = np.zeros((6, 2))
    twists[:, 0] = twist_tool
    twists[5, 0] = 0.0
    twists[5, 1] = twist_tool[5]
    q, sigma_min, lam = damped_inverse_solve(jacobian_tool, twists, sigma_threshold, damping_max)
    qa, qb = q[:, 0], q[:, 1]
    limits = np.asarray(velocity_limits, dtype=float)
    moving = np.abs(qb) > 0.0
    alpha = 1.0
    if moving.any():
        bound = (limits[moving] - np.sign(qb[moving]) * qa[moving]) / np.abs(qb[moving])
        alpha = min(1.0, max(0.0, float(bound.min())))
    qd, scale = scale_to_limits(qa + alpha * qb, limits)
    return JointVelocitySolution(qd, sigma_min, lam, scale, alpha)
