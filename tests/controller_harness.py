"""Shared test code for the controller tests: a synthetic workpiece, a test path on it, a small
IK, and a closed-loop kinematic simulation of the UR10 (no MuJoCo).

Surface (world = robot base frame): h(x, y) = z0 - κ_x (x - x0)² / 2 - κ_y y² / 2, a gently
curved dome in front of the UR10. The test path weaves across it, so the surface normal turns
about the path tangent (what the tool-axis hold is for) and the path rises and falls.

Plant: q̇ follows the commanded joint velocity through a first-order lag (τ = 6 ms, the servo),
q integrates q̇ in 1 ms substeps, and the contact force is the pad spring k·δ (4000 N/m) on the
TCP's penetration δ below the surface along its normal, sampled at the 125 Hz control instants.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import exp

import numpy as np
import pinocchio as pin

from planners.cartesian_path import ArcLengthPath
from planners.controller.converging_path import project_onto_path
from planners.controller.path_evaluator import PathEvaluator
from planners.robot import RobotModel, load_robot

DT = 0.008  # control period [s] (125 Hz)
LAG_S = 0.006  # joint-velocity servo time constant [s]
SUBSTEPS = 8  # plant substeps per control step
PAD_STIFFNESS = 4000.0  # [N/m]
SPEED = 0.05  # path speed v_d [m/s]
Q_GUESS = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 1.57])  # TCP down, tool Y along +y world

_ROBOT: RobotModel | None = None

def robot() -> RobotModel:
    """The UR10 with the default tool, loaded once per test session."""
    global _ROBOT
    if _ROBOT is None:
        _ROBOT = load_robot("ur10")
    return _ROBOT

@dataclass(frozen=True)
class Surface:
    """h(x, y) = z0 - κ_x (x - x0)² / 2 - κ_y y² / 2 [m], normal up."""

    z0: float = 0.08
    x0: float = 0.85
    kappa_x: float = 5.0  # [1/m]
    kappa_y: float = 1.0  # [1/m]

    def height(self, x: float, y: float) -> float:
        return self.z0 - 0.5 * self.kappa_x * (x - self.x0) ** 2 - 0.5 * self.kappa_y * y * y

    def normal_up(self, x: float, y: float) -> np.ndarray:
        n = np.array((self.kappa_x * (x - self.x0), self.kappa_y * y, 1.0))
        return n / np.linalg.norm(n)

    def penetration(self, p_world: np.ndarray) -> float:
        """Depth of ``p_world`` below the surface along its normal [m] (< 0 above)."""
        x, y, z = p_world
        return (self.height(x, y) - z) * self.normal_up(x, y)[2]

def weave_points(surface: Surface, n: int = 31, amplitude_m: float = 0.02,
                 y_range: tuple[float, float] = (-0.15, 0.15)) -> tuple[np.ndarray, np.ndarray]:
    """Points of a weaving curve on ``surface`` and the tool axes (-normal) there."""
    y = np.linspace(y_range[0], y_range[1], n)
    x = surface.x0 + amplitude_m * np.sin(np.pi * y / 0.15)
    z = np.array([surface.height(a, b) for a, b in zip(x, y, strict=True)])
    axes = -np.array([surface.normal_up(a, b) for a, b in zip(x, y, strict=True)])
    return np.column_stack((x, y, z)), axes

def weave_path(surface: Surface | None = None, speed: float = SPEED, **kwargs) -> ArcLengthPath:
    """A ~0.33 m weaving path on ``surface`` with tool axes, at ``speed`` [m/s]."""
    points, axes = weave_points(Surface() if surface is None else surface, **kwargs)
    return ArcLengthPath.from_points(points, speed, tool_axes_world=axes)

def desired_rotation(path: ArcLengthPath, s: float) -> np.ndarray:
    """R_world_tool with Y on the path tangent and Z on the tool axis (made normal to Y)."""
    y = path.unit_tangent(s)
    z = path.tool_axis(s)
    z = z - (z @ y) * y
    z /= np.linalg.norm(z)
    return np.column_stack((np.cross(y, z), y, z))

def solve_ik(rob: RobotModel, p_world: np.ndarray, R_world_tool: np.ndarray,
             q_start: np.ndarray = Q_GUESS, iterations: int = 200) -> np.ndarray:
    """q with the TCP at (p_world, R_world_tool): damped least squares on the SE(3) error."""
    data = rob.model.createData()
    target = pin.SE3(R_world_tool, np.asarray(p_world, dtype=float))
    q = np.array(q_start, dtype=float)
    for _ in range(iterations):
        pin.framesForwardKinematics(rob.model, data, q)
        current = data.oMf[rob.tcp_frame_id]
        error = pin.log6(current.actInv(target)).vector  # in the TCP frame
        if np.linalg.norm(error) < 1e-13:
            break
        J = pin.computeFrameJacobian(rob.model, data, q, rob.tcp_frame_id, pin.LOCAL)
        J = pin.Jlog6(current.actInv(target)) @ J
        q = q + J.T @ np.linalg.solve(J @ J.T + 1e-12 * np.eye(6), error)
    else:
        raise RuntimeError("IK did not converge")
    return q

def start_configuration(path: ArcLengthPath, s: float = 0.0, height_m: float = 0.0,
                        lateral_m: float = 0.0) -> np.ndarray:
    """q with the TCP at P̄(s) + lateral_m·x_d - height_m·z_d in the desired orientation."""
    R = desired_rotation(path, s)
    p = path.position(s) + lateral_m * R[:, 0] - height_m * R[:, 2]
    return solve_ik(robot(), p, R)

@dataclass(frozen=True)
class SimResult:
    """Closed-loop trajectory at the control instants (world frame, SI)."""

    t: np.ndarray  # (N,) [s]
    q: np.ndarray  # (N, 6) joint positions [rad]
    p_world: np.ndarray  # (N, 3) TCP position
    v_world: np.ndarray  # (N, 3) actual TCP velocity
    R_world_tool: np.ndarray  # (N, 3, 3)
    force: np.ndarray  # (N,) measured normal force [N]
    in_contact: np.ndarray  # (N,) bool
    scaled_arc_length: np.ndarray  # (N,) controller's s̄_c
    e_axis: np.ndarray  # (N,) reported tool-axis roll error
    done: np.ndarray  # (N,) bool
    joint_velocity_cmd: np.ndarray  # (N, 6)
    impact_time: float | None  # first contact [s]
    impact_normal_velocity: float | None  # TCP speed into the surface at first contact [m/s]
    peak_force_after_impact: float | None  # [N]


def simulate(controller, q0: np.ndarray, surface: Surface, duration_s: float,
             lag_s: float = LAG_S, stop_when_done: bool = True) -> SimResult:
    """Run ``controller`` on the kinematic UR10 plant from rest at ``q0`` (module docstring)."""
    rob = controller.robot
    model, data, fid = rob.model, rob.model.createData(), rob.tcp_frame_id
    h = DT / SUBSTEPS
    alpha = 1.0 - exp(-h / lag_s)
    q = np.array(q0, dtype=float)
    qd = np.zeros(6)
    controller.reset(q)
    rows = []
    impact_time = impact_velocity = None
    pin.framesForwardKinematics(model, data, q)
    previous_depth = surface.penetration(data.oMf[fid].translation)
    n_steps = int(round(duration_s / DT))
    for k in range(n_steps):
        pin.framesForwardKinematics(model, data, q)
        pose = data.oMf[fid]
        p = pose.translation.copy()
        depth = surface.penetration(p)
        force = PAD_STIFFNESS * max(depth, 0.0)
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        command = controller.command(q, force, depth > 0.0, DT)
        rows.append((k * DT, q.copy(), p, J[:3] @ qd, pose.rotation.copy(), force, depth > 0.0,
                     command.scaled_arc_length, command.e_axis, command.done,
                     command.joint_velocity))
        if command.done and stop_when_done:
            break
        for i in range(SUBSTEPS):
            qd = qd + alpha * (command.joint_velocity - qd)
            q = q + h * qd
            if impact_time is None:
                pin.framesForwardKinematics(model, data, q)
                p_sub = data.oMf[fid].translation
                depth_sub = surface.penetration(p_sub)
                if depth_sub > 0.0 >= previous_depth:
                    impact_time = k * DT + (i + 1) * h
                    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
                    n_up = surface.normal_up(p_sub[0], p_sub[1])
                    impact_velocity = float(-(J[:3] @ qd) @ n_up)
                previous_depth = depth_sub
    cols = list(zip(*rows, strict=True))
    arrays = [np.array(c) for c in cols]
    t, force = arrays[0], arrays[5]
    peak = None if impact_time is None else float(np.max(force[t >= impact_time], initial=0.0))
    return SimResult(*arrays, impact_time, impact_velocity, peak)

def lateral_errors(path: ArcLengthPath, p_world: np.ndarray) -> np.ndarray:
    """Distance of each TCP position to P̄ in the plane normal to the tool axis [m].

    The component along the tool axis is the pad compression (the force loop's business)."""
    out = np.empty(len(p_world))
    evaluator = PathEvaluator(path)
    hint = None
    for i, p in enumerate(p_world):
        hint = project_onto_path(evaluator, p, hint)
        n = path.tool_axis(hint)
        dc = p - path.position(hint)
        out[i] = np.linalg.norm(dc - (dc @ n) * n)
    return out
