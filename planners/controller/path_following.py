"""The paper's path-following + force controller (docs/paper.md §5-6), MuJoCo-free.

Per step (``PathFollowingController.command``):

1. TCP pose and tool Jacobian J_t (one Pinocchio pass).
2. Projection onto P̄ near the last s̄_c (eq. 20), DC (eq. 21), converging tangent t and Q''
   (eqs. 22-23). DC's component along the tool Z axis is left to the force / landing channel
   (eq. 34's selection): the converging path acts in the tool's motion plane. Beyond the paper,
   t and Q'' are those of the path averaged over s̄_c ± ``reference_filter_s`` (what the
   orientation loop can follow; point values alias on a cornered path), and the tool moves
   along the secant of P̄ ahead of s̄_c plus the same β_s DC (``travel_world``).
3. Direction of travel = tool Y: angles θ, ψ vs θ_d, ψ_d of t (eqs. 25-26), feedforward ε_j
   (eqs. 27-28), PID law u_j (eq. 29), base angular velocity ω_b (eq. 30). Beyond the paper,
   where t turns about the tool axis faster than ``heading_rate_max_rad_s``, the law follows
   ``HeadingGovernor``'s rate-limited reference instead of t (heading.py).
4. Optional (``hold_tool_axis``): the rate about tool Y from ``ToolAxisHold`` (tool_axis.py),
   its feedforward from the averaged path and tool axis.
5. Along tool Z: in contact the impedance law (eq. 33); out of contact the landing law
   (landing.py).
6. q̇_d = J_t⁻¹ [v; ω_ee] (eqs. 31-32, 34), damped near singularities, scaled into the joint
   velocity limits, the rate about the tool axis (the heading, which moves neither pad nor
   contact) first (``heading_last_joint_velocity_command``). v = v_d û + (0, 0, v_f), û the
   travel direction in the tool frame (``travel_twist``): eq. 34's (0, v_d, v_f) while tool Y
   is on it; when the heading lags (a corner sharper than the tool turns at v_d) the tool keeps
   to the path instead of leaving it along its Y axis, and the path's component along the tool
   axis is fed forward.

At the path end (s̄_c = duration) the command latches to "done": no travel, no rotation, lift
off along -Z at ``lift_off_speed_mps`` until ``lift_off_height_m`` above the planned surface.
"""

from __future__ import annotations

from math import sqrt

import numpy as np

from planners.cartesian_path import ArcLengthPath
from planners.controller.base import PathControllerBase
from planners.controller.command import ControlCommand
from planners.controller.converging_path import converging_path_state
from planners.controller.gains import ControllerGains
from planners.controller.heading import HeadingGovernor
from planners.controller.joint_velocity import (
    heading_last_joint_velocity_command,
    travel_twist,
)
from planners.controller.landing import landing_normal_speed
from planners.controller.orientation import (
    OrientationPID,
    base_angular_velocity,
    orientation_feedforward,
    tool_angular_velocity,
    velocity_direction_angles,
)
from planners.controller.tcp_state import tcp_state
from planners.controller.tool_axis import (
    ToolAxisHold,
    ToolAxisReference,
    desired_roll_rate,
    replace_roll_rate,
    tool_axis_roll_error,
)
from planners.robot import RobotModel


class PathFollowingController(PathControllerBase):
    """Converging-path orientation control + impedance force control (Wen & Pagilla 2021).

    Args:
        robot: the arm with its tool (``planners.robot.load_robot``).
        path: the desired path P̄(s̄) in the robot base (world) frame; needs tool axes when
            ``hold_tool_axis``.
        gains: ``ControllerGains``.
        force_target_N: f_d [N], contact normal force to hold.
        hold_tool_axis: also steer the rotation about the direction of travel so the tool Z axis
            follows ``path.tool_axis`` (beyond the paper, tool_axis.py); ``False`` is the paper's
            two-angle law.
    """

    def __init__(
        self,
        robot: RobotModel,
        path: ArcLengthPath,
        gains: ControllerGains = ControllerGains(),  # noqa: B008 - frozen, immutable
        force_target_N: float = 10.0,
        hold_tool_axis: bool = True,
    ) -> None:
        super().__init__(robot, path, gains, force_target_N, hold_tool_axis)
        self._pid = OrientationPID(
            (gains.k_p1, gains.k_p2), (gains.k_d1, gains.k_d2), (gains.k_i1, gains.k_i2),
            gains.orientation_integral_limit)
        self._axis_hold = ToolAxisHold(gains.k_p_axis, gains.k_i_axis, gains.axis_integral_limit)
        self._heading = HeadingGovernor(gains.heading_rate_max_rad_s)

    def reset(self, q: np.ndarray) -> None:
        """Start at ``q`` [rad]: s̄_c from the TCP projected on the whole path; zero integrators."""
        super().reset(q)
        self._pid.reset()
        self._axis_hold.reset()
        self._heading.reset()

    def command(
        self, q: np.ndarray, normal_force_N: float, in_contact: bool, dt: float
    ) -> ControlCommand:
        """Joint-velocity command for configuration ``q`` [rad].

        Args:
            q: joint positions (6,) [rad].
            normal_force_N: measured contact normal force f_c [N], positive when pressing.
            in_contact: whether the tool touches the workpiece (selects eq. 33 or the landing law).
            dt: control period [s] (integrators and the error-rate difference).
        """
        q = self._checked_inputs(q, normal_force_N, dt)
        g = self.gains
        state = tcp_state(self.robot, self._data, q)
        R = state.R_world_tool
        z_tool = R[:, 2]
        cp = converging_path_state(self._evaluator, state.p_world, self._scaled_arc_length,
                                   self._window_s, g.beta_s, normal_world=z_tool,
                                   filter_half_width_s=g.reference_filter_s,
                                   travel_span_s=2.0 * g.travel_lookahead_s)
        self._scaled_arc_length = cp.scaled_arc_length
        normal_distance = -float(cp.dc_world @ z_tool)
        if cp.scaled_arc_length >= self._evaluator.duration_s:
            self._done = True
        if self._done:
            return self._lift_off(state, cp.scaled_arc_length, cp.dc_world, normal_distance)

        speed = self._speed * self._travel.update(normal_force_N, in_contact, dt)

        e_axis = 0.0
        axis = None
        if self._evaluator.has_tool_axis:
            axis = self._evaluator.tool_axis_averaged(cp.scaled_arc_length,
                                                      g.reference_filter_s)
            e_axis = tool_axis_roll_error(R, axis.axis_world)

        # Direction of travel (eqs. 25-30), toward t turned no faster than the wrist can
        # (heading.py): the governed reference where t turns faster.
        t = cp.tangent_world
        rate = speed / sqrt(float(t @ t))  # ds̄/dt along Q, as for ε_j
        governed = self._heading.update(t, z_tool if axis is None else axis.axis_world, dt)
        if governed is None:
            direction, direction_rate, direction_speed = t, cp.curvature_world, speed
            roll_tangent = cp.path_tangent_world
            roll_tangent_rate = cp.path_tangent_derivative_world
        else:  # a unit direction with its time rate: ε_j at ds̄/dt = 1
            direction, direction_rate, direction_speed = (
                governed.direction_world, governed.direction_rate_world, 1.0)
            roll_tangent = governed.direction_world
            # per unit s̄ as desired_roll_rate takes it; its term is multiplied there by the
            # direction's component along the axis, which is 0: nothing lost at rest (rate 0)
            roll_tangent_rate = (governed.direction_rate_world / rate if rate > 0.0
                                 else np.zeros(3))
        y_tool = R[:, 1]
        angles = velocity_direction_angles(y_tool)
        desired = velocity_direction_angles(direction)
        feedforward = orientation_feedforward(direction, direction_rate, direction_speed)
        law = self._pid.update(angles, desired, feedforward, dt)
        omega_world = base_angular_velocity(law.u_1, law.u_2, angles.theta)
        if self.hold_tool_axis:
            reference = ToolAxisReference(e_axis, desired_roll_rate(
                roll_tangent, roll_tangent_rate, axis.axis_world, axis.axis_rate_world, rate))
            omega_world = replace_roll_rate(
                omega_world, y_tool, self._axis_hold.update(reference, dt))

        # Along the tool axis (eq. 33 or the landing law).
        if in_contact:
            v_f = self._force.update(normal_force_N, True, dt, normal_distance)
        else:
            v_f = landing_normal_speed(normal_distance, g.landing_speed_mps, g.landing_gain,
                                 g.landing_margin_m, g.landing_speed_max_mps)

        twist = travel_twist(tool_angular_velocity(R, omega_world), R.T @ cp.travel_world, speed,
                             v_f)  # eqs. 31-32, 34
        solution = heading_last_joint_velocity_command(
            state.jacobian_tool, twist, self._limits, g.sigma_threshold, g.damping_max)
        return ControlCommand(
            joint_velocity=solution.joint_velocity,
            scaled_arc_length=cp.scaled_arc_length,
            dc_world=cp.dc_world,
            e_1=law.e_1,
            e_2=law.e_2,
            e_axis=e_axis,
            v_f=v_f,
            normal_distance_m=normal_distance,
            sigma_min=solution.sigma_min,
            velocity_scale=solution.velocity_scale,
            done=False,
        )
