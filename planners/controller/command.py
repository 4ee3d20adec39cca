"""The controllers' output: a joint-velocity command and its diagnostics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class ControlCommand:
    """One control step's joint-velocity command with what produced it (world frame, SI)."""

    joint_velocity: np.ndarray  # q̇_d (6,) [rad/s], within robot.velocity_limits
    scaled_arc_length: float  # s̄_c of the reference [s]
    dc_world: np.ndarray  # DC = p_c - p_d (3,) [m] (eq. 21)
    e_1: float  # θ - θ_d [rad] (eq. 27)
    e_2: float  # ψ - ψ_d [rad] (eq. 28)
    e_axis: float  # roll of the tool Z off path.tool_axis about tool Y [rad] (0: no axes)
    v_f: float  # commanded velocity along tool Z [m/s], + into the surface
    normal_distance_m: float  # (p_d - p_c)·z_tool: estimated height above the planned surface
    sigma_min: float  # smallest singular value of the tool Jacobian
    velocity_scale: float  # <= 1: factor applied to stay within the joint velocity limits
    done: bool  # s̄_c reached the path end: no more travel, lifting off

