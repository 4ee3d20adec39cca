"""Joint waypoints for the planner tests: Pinocchio IK of a smooth curve over a table.

The curve (UR10/UR5 base frame) runs along y with a weave in x and a bump in z, the tool z axis
points down and the tool y axis along the direction of travel. ``scale`` shrinks it about its
centre for the smaller UR5.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from planners.inverse_kinematics import solve_tcp_ik

SEED_Q = np.array([0.0, -1.2, 1.5, -1.9, -1.5708, 0.0])


CENTRES = {"ur10": (0.85, 0.0, 0.085), "ur5": (0.5, 0.0, 0.1)}


def curve_points(count: int, scale: float = 1.0,
                 centre: tuple[float, float, float] = CENTRES["ur10"]):
    """``count`` points (count, 3) [m] and unit travel directions of a ~0.49 m curve."""
    u = np.linspace(0.0, 1.0, count)
    centre = np.asarray(centre)
    offset = np.stack([0.06 * np.sin(1.5 * np.pi * u), -0.22 + 0.44 * u,
                       0.035 * np.cos(2.0 * np.pi * u)], axis=1)
    tangent = np.stack([0.06 * 1.5 * np.pi * np.cos(1.5 * np.pi * u), np.full_like(u, 0.44),
                        -0.035 * 2.0 * np.pi * np.sin(2.0 * np.pi * u)], axis=1)
    return centre + scale * offset, tangent / np.linalg.norm(tangent, axis=1, keepdims=True)


def tool_poses(count: int, scale: float, centre: tuple[float, float, float]) -> list[pin.SE3]:
    """TCP targets: z down, y along the horizontal travel direction."""
    points, tangents = curve_points(count, scale, centre)
    poses = []
    for p, t in zip(points, tangents, strict=True):
        z = np.array([0.0, 0.0, -1.0])
        y = t - (t @ z) * z
        y /= np.linalg.norm(y)
        poses.append(pin.SE3(np.column_stack([np.cross(y, z), y, z]), p))
    return poses


def ik_waypoints(robot, count: int, scale: float = 1.0) -> np.ndarray:
    """Joint waypoints (count, 6) [rad] by ``solve_tcp_ik``, each seeded by the last."""
    q = SEED_Q.copy()
    out = []
    for target in tool_poses(count, scale, CENTRES[robot.name]):
        result = solve_tcp_ik(robot, target, q, max_iterations=400, tolerance=1e-12)
        if result.position_error_m > 1e-9:
            raise RuntimeError(f"IK did not converge: residual {result.position_error_m:.2e} m")
        q = result.q
        out.append(q.copy())
    return np.array(out)
