"""Joint waypoints of a finishing path: tool poses on the surface -> IK on one branch."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planners.inverse_kinematics import solve_tcp_ik
from planners.robot import RobotModel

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

    @classmethod
    def along(cls, points_world: np.ndarray, normals_world: np.ndarray,
              travel_world: np.ndarray) -> FinishingPath:
        """Tool frames at surface points: z into the surface (-normal), y along the direction
        of travel made normal to z, x = y × z."""
        z_tool = -np.asarray(normals_world, dtype=float)
        travel = np.asarray(travel_world, dtype=float)
        y_tool = travel - np.sum(travel * z_tool, axis=1, keepdims=True) * z_tool
        y_tool /= np.linalg.norm(y_tool, axis=1, keepdims=True)
        x_tool = np.cross(y_tool, z_tool)
        return cls(np.asarray(points_world, dtype=float), -z_tool,
                   np.stack([x_tool, y_tool, z_tool], axis=2))


@dataclass(frozen=True)
class JointWaypoints:
    q: np.ndarray  # (N, 6) [rad]
    path: FinishingPath
    position_errors_m: np.ndarray  # (N,) IK residuals
    rotation_errors_rad: np.ndarray  # (N,)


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
