"""TCP pose and tool-frame Jacobian from one kinematics pass (shared by the controllers)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planners.robot import RobotModel


@dataclass(frozen=True, slots=True)
class TcpState:
    """TCP kinematics at one configuration."""

    R_world_tool: np.ndarray  # (3, 3): columns are the tool x, y, z axes in the world
    p_world: np.ndarray  # TCP position [m]
    jacobian_tool: np.ndarray  # (6, 6) J_t, rows [v; ω] in the tool frame (pin.LOCAL)


def checked_configuration(q: np.ndarray, nq: int) -> np.ndarray:
    """``q`` as a float array of shape (nq,); ``ValueError`` on a wrong shape or NaN/inf."""
    q = np.asarray(q, dtype=float)
    if q.shape != (nq,):
        raise ValueError(f"q must have shape ({nq},), got {q.shape}")
    if not np.isfinite(q).all():
        raise ValueError(f"q contains non-finite values: {q}")
    return q


def tcp_state(robot: RobotModel, data: pin.Data, q: np.ndarray) -> TcpState:
    """Forward kinematics + the LOCAL TCP Jacobian, once (``q`` already checked)."""
    pin.framesForwardKinematics(robot.model, data, q)
    jacobian = pin.computeFrameJacobian(robot.model, data, q, robot.tcp_frame_id, pin.LOCAL)
    pose = data.oMf[robot.tcp_frame_id]
    return TcpState(pose.rotation, pose.translation, jacobian)
