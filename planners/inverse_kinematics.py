"""Inverse kinematics of the TCP by damped least squares on Pinocchio's model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planners.robot import RobotModel


@dataclass(frozen=True)
class IKResult:
    q: np.ndarray  # joint positions [rad]
    position_error_m: float  # |p_tcp - p_target| at q
    rotation_error_rad: float  # angle of R_tcp^T R_target at q
    iterations: int


def solve_tcp_ik(
    robot: RobotModel,
    T_world_tcp: pin.SE3,
    q_seed: np.ndarray,
    max_iterations: int = 200,
    tolerance: float = 1e-10,
    damping: float = 1e-6,
) -> IKResult:
    """Joint positions that put the TCP at ``T_world_tcp``, starting from ``q_seed`` [rad].

    Damped Gauss-Newton on the SE(3) log error in the TCP frame; steps are limited to 0.2 rad so
    the solution stays on the seed's branch. Joint limits are respected by clipping. The caller
    checks the returned residuals.
    """
    model, data = robot.model, robot.new_data()
    q = np.array(q_seed, dtype=float)
    iterations = 0
    for iterations in range(1, max_iterations + 1):  # noqa: B007 (reported below)
        pin.framesForwardKinematics(model, data, q)
        T_tcp_target = data.oMf[robot.tcp_frame_id].actInv(T_world_tcp)
        err = pin.log6(T_tcp_target).vector
        if err @ err < tolerance**2:
            break
        J = pin.computeFrameJacobian(model, data, q, robot.tcp_frame_id, pin.LOCAL)
        J = pin.Jlog6(T_tcp_target) @ J
        dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), err)
        scale = min(1.0, 0.2 / max(1e-12, np.abs(dq).max()))
        q = np.clip(q + scale * dq, robot.position_lower, robot.position_upper)
    pin.framesForwardKinematics(model, data, q)
    T = data.oMf[robot.tcp_frame_id]
    rot_err = float(np.linalg.norm(pin.log3(T.rotation.T @ T_world_tcp.rotation)))
    position_error = float(np.linalg.norm(T.translation - T_world_tcp.translation))
    return IKResult(q, position_error, rot_err, iterations)
