"""The finishing path on the blade and its joint waypoints (surface points -> tool poses -> IK)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planners.inverse_kinematics import solve_tcp_ik
from planners.robot import RobotModel
from surface_finish_env.workpiece import Workpiece

# A configuration of a UR10/UR5 with the tool pointing down in front of the base: the IK seed of
# the first waypoint (the rest are seeded by their predecessor, which keeps one branch).
DEFAULT_SEED_Q = np.array([0.0, -1.2, 1.5, -1.9, -1.5708, 0.0])


class UnreachableWaypointError(ValueError):
    """A tool pose on the path has no IK solution within tolerance."""


@dataclass(frozen=True)
class FinishingPath:
    """Surface points of the finishing path and the tool frames there, in the world frame."""

    points_world: np.ndarray  # (N, 3) [m], on the surface
    normals_world: np.ndarray  # (N, 3) unit outward surface normals
    R_world_tool: np.ndarray  # (N, 3, 3) tool frames: z = -normal, y along travel


@dataclass(frozen=True)
class JointWaypoints:
    q: np.ndarray  # (N, 6) [rad]
    path: FinishingPath
    position_errors_m: np.ndarray  # (N,) IK residuals
    rotation_errors_rad: np.ndarray  # (N,)


def finishing_path(
    workpiece: Workpiece,
    count: int = 44,
    span_range_m: tuple[float, float] = (-0.22, 0.22),
    chord_centre_m: float = 0.02,
    chord_amplitude_m: float = 0.03,
) -> FinishingPath:
    """``count`` surface points, equally spaced in arc length, along a path that runs along the
    span and weaves across the chord: x(y) = chord_centre + chord_amplitude sin(pi y / y_end)
    in the workpiece frame. The tool z axis points into the surface (-normal) and its y axis along
    the direction of travel."""
    if count < 2:
        raise ValueError(f"count must be >= 2, got {count}")
    y0, y1 = span_range_m
    half_span = 0.5 * workpiece.geometry.span_m
    if not (-half_span < y0 < y1 < half_span):
        raise ValueError(f"span_range_m {span_range_m} must lie inside (-{half_span}, {half_span})")

    def chord(y: np.ndarray) -> np.ndarray:
        return chord_centre_m + chord_amplitude_m * np.sin(np.pi * y / max(abs(y0), abs(y1)))

    y_dense = np.linspace(y0, y1, 4001)
    p_dense, _ = workpiece.surface_point(chord(y_dense), y_dense)
    s_dense = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p_dense, axis=0), axis=1))])
    y = np.interp(np.linspace(0.0, s_dense[-1], count), s_dense, y_dense)
    x = chord(y)
    points, normals = workpiece.surface_point(x, y)
    # Direction of travel: derivative of the surface curve, made orthogonal to the tool axis.
    eps = 1e-6
    ahead, _ = workpiece.surface_point(chord(y + eps), y + eps)
    behind, _ = workpiece.surface_point(chord(y - eps), y - eps)
    travel = ahead - behind
    z_tool = -normals
    y_tool = travel - np.sum(travel * z_tool, axis=1, keepdims=True) * z_tool
    y_tool /= np.linalg.norm(y_tool, axis=1, keepdims=True)
    x_tool = np.cross(y_tool, z_tool)
    R = np.stack([x_tool, y_tool, z_tool], axis=2)
    return FinishingPath(points, normals, R)


def joint_waypoints(
    robot: RobotModel,
    path: FinishingPath,
    q_seed: np.ndarray | None = None,
    position_tolerance_m: float = 1e-6,
    rotation_tolerance_rad: float = 1e-5,
    continuation_step_m: float = 0.005,
    max_joint_step_rad: float = 0.3,
) -> JointWaypoints:
    """IK of every tool pose of ``path`` on one consistent branch, shape (N, 6).

    Between consecutive poses the solution is carried along intermediate poses at most
    ``continuation_step_m`` apart (screw interpolation), each seeded by the previous one, so
    sparse waypoints stay on the seed's branch. Raises ``UnreachableWaypointError`` naming the
    point and its residual when a pose cannot be reached within tolerance, or when the joints
    jump by more than ``max_joint_step_rad`` between continuation steps (a branch switch).
    """
    seed = DEFAULT_SEED_Q if q_seed is None else np.asarray(q_seed, dtype=float)
    poses = [pin.SE3(R, p) for p, R in zip(path.points_world, path.R_world_tool, strict=True)]
    qs, pos_err, rot_err = [], [], []
    for i, target in enumerate(poses):
        if i == 0:
            steps = [target]
        else:
            twist = pin.log6(poses[i - 1].actInv(target))
            n = max(1, int(np.ceil(np.linalg.norm(target.translation - poses[i - 1].translation)
                                   / continuation_step_m)))
            steps = [poses[i - 1] * pin.exp6(twist * (k / n)) for k in range(1, n + 1)]
        for pose in steps:
            result = solve_tcp_ik(robot, pose, seed, max_iterations=400 if i == 0 else 100)
            if i > 0 and np.abs(result.q - seed).max() > max_joint_step_rad:
                raise UnreachableWaypointError(
                    f"waypoint {i} at {np.round(target.translation, 4).tolist()} m: IK left "
                    f"the branch of waypoint {i - 1} (joint step "
                    f"{np.abs(result.q - seed).max():.3f} rad)"
                )
            seed = result.q
        if result.position_error_m > position_tolerance_m or (
            result.rotation_error_rad > rotation_tolerance_rad
        ):
            raise UnreachableWaypointError(
                f"waypoint {i} at {np.round(target.translation, 4).tolist()} m is unreachable "
                f"for {robot.name}: IK residual {result.position_error_m:.2e} m, "
                f"{result.rotation_error_rad:.2e} rad"
            )
        qs.append(result.q)
        pos_err.append(result.position_error_m)
        rot_err.append(result.rotation_error_rad)
    return JointWaypoints(np.array(qs), path, np.array(pos_err), np.array(rot_err))


def blade_waypoints(
    robot: RobotModel, count: int = 44, workpiece: Workpiece | None = None
) -> JointWaypoints:
    """The default task's joint waypoints: ``count`` points of the finishing path on the blade."""
    workpiece = Workpiece() if workpiece is None else workpiece
    return joint_waypoints(robot, finishing_path(workpiece, count))
