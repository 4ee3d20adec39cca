"""What the paper's controller and the naive controller share: set-up, input checks, the force
loop, the travel gate, the reset on the path and the lift-off at the path end."""

from __future__ import annotations

from math import isfinite

import numpy as np

from planners.cartesian_path import ArcLengthPath
from planners.controller.command import ControlCommand
from planners.controller.converging_path import project_onto_path
from planners.controller.force import ImpedanceForceControl
from planners.controller.gains import ControllerGains
from planners.controller.joint_velocity import joint_velocity_command, tool_twist
from planners.controller.path_evaluator import PathEvaluator
from planners.controller.tcp_state import TcpState, checked_configuration, tcp_state
from planners.controller.travel_gate import TravelGate
from planners.robot import RobotModel

_ZERO3 = np.zeros(3)


class PathControllerBase:
    """Common state of a path-following force controller; subclasses write ``command``."""

    def __init__(
        self,
        robot: RobotModel,
        path: ArcLengthPath,
        gains: ControllerGains,
        force_target_N: float,
        hold_tool_axis: bool,
    ) -> None:
        if not (isfinite(force_target_N) and force_target_N >= 0.0):
            raise ValueError(f"force_target_N must be finite and >= 0, got {force_target_N}")
        if hold_tool_axis and path.tool_axis_spline is None:
            raise ValueError("hold_tool_axis needs a path built with tool_axes_world")
        self.robot = robot
        self.path = path
        self.gains = gains
        self.force_target_N = float(force_target_N)
        self.hold_tool_axis = bool(hold_tool_axis)
        self._data = robot.model.createData()
        self._evaluator = PathEvaluator(path)
        self._speed = float(path.speed_mps)
        self._window_s = gains.projection_window_m / self._speed
        self._force = ImpedanceForceControl.from_gains(gains, force_target_N,
                                                       robot.tool.pad_stiffness_N_per_m)
        self._travel = TravelGate(gains.travel_ramp_s, gains.travel_force_fraction,
                                  force_target_N)
        self._limits = np.asarray(robot.velocity_limits, dtype=float)
        self._scaled_arc_length: float | None = None
        self._done = False

    @property
    def scaled_arc_length(self) -> float | None:
        """s̄_c of the last reference [s] (``None`` before ``reset``)."""
        return self._scaled_arc_length

    def reset(self, q: np.ndarray) -> None:
        """Start at ``q`` [rad]: s̄_c from the TCP projected on the whole path (eq. 20,
        ``project_onto_path`` without a hint); integrators and the travel gate at zero."""
        q = checked_configuration(q, self.robot.nq)
        state = tcp_state(self.robot, self._data, q)
        self._scaled_arc_length = project_onto_path(self._evaluator, state.p_world, None,
                                                    self._window_s)
        self._force.reset()
        self._travel.reset()
        self._done = False

    def _checked_inputs(self, q: np.ndarray, normal_force_N: float, dt: float) -> np.ndarray:
        if self._scaled_arc_length is None:
            raise RuntimeError("call reset(q) before command()")
        q = checked_configuration(q, self.robot.nq)
        if not isfinite(normal_force_N):
            raise ValueError(f"normal_force_N must be finite, got {normal_force_N}")
        if not (isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be positive and finite, got {dt}")
        return q

    def _lift_off(
        self, state: TcpState, s: float, dc_world: np.ndarray, normal_distance: float
    ) -> ControlCommand:
        """At the path end: no travel, no rotation, lift along -Z to ``lift_off_height_m``."""
        g = self.gains
        v_f = -g.lift_off_speed_mps if normal_distance < g.lift_off_height_m else 0.0
        solution = joint_velocity_command(state.jacobian_tool, tool_twist(_ZERO3, 0.0, v_f),
                                          self._limits, g.sigma_threshold, g.damping_max)
        return ControlCommand(solution.joint_velocity, s, dc_world, 0.0, 0.0, 0.0, v_f,
                              normal_distance, solution.sigma_min, solution.velocity_scale, True)
