"""The naive controller: proportional tracking of the nearest path point, same force loop.

No converging path, no orientation feedforward, no landing law:

    v_world = v_d ŧ(s̄_c) + k_p (I - z zᵀ)(p_d - p_c) + k_pn z zᵀ (p_d - p_c) + v_f z,
    ω_world = k_R log(R_d R_world_toolᵀ),

with p_d the nearest path point (eq. 20, same windowed projection), z the tool axis, v_f from the
same impedance loop (eq. 33, integrator frozen out of contact) in and out of contact, and R_d the
frame with Y on the path tangent and Z on the desired tool axis (``hold_tool_axis``) or on the
current tool axis made normal to the tangent. ``k_pn`` (default 0) is the P gain along the tool
axis: the literal 3-D law v_d ŧ + k_p (p_d - p_c) is ``normal_position_gain = position_gain``;
the default leaves the normal to the force loop (eq. 34's selection), because the pressed tool
sits f_d / k_pad below the planned surface and a normal P term fights the force loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import isfinite, sqrt

import numpy as np
import pinocchio as pin

from planners.cartesian_path import ArcLengthPath
from planners.controller.base import PathControllerBase
from planners.controller.command import ControlCommand
from planners.controller.converging_path import distance_vector, project_onto_path
from planners.controller.gains import ControllerGains
from planners.controller.joint_velocity import joint_velocity_command
from planners.controller.orientation import (
    tool_angular_velocity,
    velocity_direction_angles,
    wrap_angle,
)
from planners.controller.tcp_state import tcp_state
from planners.controller.tool_axis import tool_axis_roll_error
from planners.robot import RobotModel
from planners.vector3 import cross3


@dataclass(frozen=True)
class NaiveGains:
    """Proportional gains of ``NaiveController``."""

    position_gain: float = 5.0  # k_p, in the plane normal to the tool axis [1/s]
    normal_position_gain: float = 0.0  # k_pn, along the tool axis [1/s]
    orientation_gain: float = 10.0  # k_R [1/s]

    def __post_init__(self) -> None:
        for name in ("position_gain", "normal_position_gain", "orientation_gain"):
            value = getattr(self, name)
            if not (isfinite(value) and value >= 0.0):
                raise ValueError(f"NaiveGains.{name} must be finite and >= 0, got {value}")


class NaiveController(PathControllerBase):
    """Nearest-point P tracking + eq. 33 force loop; same interface as the paper's controller.

    Args: as ``PathFollowingController``, plus ``naive_gains`` (``NaiveGains``). From ``gains``
    it uses the force loop (k_fp, k_fd, force_integral_limit_N_s), the projection window, the
    damped inverse and the lift-off at the path end.
    """

    def __init__(
        self,
        robot: RobotModel,
        path: ArcLengthPath,
        gains: ControllerGains = ControllerGains(),  # noqa: B008 - frozen, immutable
        force_target_N: float = 10.0,
        hold_tool_axis: bool = True,
        naive_gains: NaiveGains = NaiveGains(),  # noqa: B008 - frozen, immutable
    ) -> None:
        super().__init__(robot, path, gains, force_target_N, hold_tool_axis)
        self.naive_gains = naive_gains

    def command(
        self, q: np.ndarray, normal_force_N: float, in_contact: bool, dt: float
    ) -> ControlCommand:
        """Joint-velocity command; arguments as ``PathFollowingController.command``."""
        q = self._checked_inputs(q, normal_force_N, dt)
        g, ng = self.gains, self.naive_gains
        state = tcp_state(self.robot, self._data, q)
        R = state.R_world_tool
        z_tool = R[:, 2]
        s = project_onto_path(self._evaluator, state.p_world, self._scaled_arc_length,
                              self._window_s)
        sample = self._evaluator.sample(s)
        s = sample.scaled_arc_length
        self._scaled_arc_length = s
        dc = distance_vector(state.p_world, sample.position_world)
        normal_distance = -float(dc @ z_tool)
        if s >= self._evaluator.duration_s:
            self._done = True
        if self._done:
            return self._lift_off(state, s, dc, normal_distance)

        t = sample.tangent_world
        y_d = t / sqrt(float(t @ t))
        error = -dc
        error_normal = float(error @ z_tool)
        speed = self._speed * self._travel.update(normal_force_N, in_contact, dt)
        v_world = (speed * y_d + ng.position_gain * (error - error_normal * z_tool)
                   + ng.normal_position_gain * error_normal * z_tool)
        e_axis = 0.0
        axis = z_tool
        if self._evaluator.has_tool_axis:
            path_axis = self._evaluator.tool_axis(s).axis_world
            e_axis = tool_axis_roll_error(R, path_axis)
            if self.hold_tool_axis:
                axis = path_axis
        z_d = axis - float(axis @ y_d) * y_d
        z_d /= sqrt(float(z_d @ z_d))
        R_d = np.empty((3, 3))
        R_d[:, 0] = cross3(y_d, z_d)
        R_d[:, 1] = y_d
        R_d[:, 2] = z_d
        omega_world = ng.orientation_gain * pin.log3(R_d @ R.T)
        v_f = self._force.update(normal_force_N, in_contact, dt, normal_distance)
        twist = np.empty(6)
        twist[:3] = R.T @ v_world
        twist[2] += v_f
        twist[3:] = tool_angular_velocity(R, omega_world)
        sol = joint_velocity_command(state.jacobian_tool, twist, self._limits,
                                     g.sigma_threshold, g.damping_max)
        angles = velocity_direction_angles(R[:, 1])
        desired = velocity_direction_angles(y_d)
        return ControlCommand(
            joint_velocity=sol.joint_velocity,
            scaled_arc_length=s,
            dc_world=dc,
            e_1=wrap_angle(angles.theta - desired.theta),
            e_2=angles.psi - desired.psi,
            e_axis=e_axis,
            v_f=v_f,
            normal_distance_m=normal_distance,
            sigma_min=sol.sigma_min,
            velocity_scale=sol.velocity_scale,
            done=False,
        )
