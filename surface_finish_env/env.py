"""``SurfaceFinish-v1``: a UR arm polishing a part along a path at constant speed and force."""

from __future__ import annotations

import math
import os
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import pinocchio as pin
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from planners.controller.converging_path import project_onto_path
from planners.controller.path_evaluator import PathEvaluator
from planners.inverse_kinematics import solve_tcp_ik
from planners.parts import Workpiece, check_robot_reach, default_placement, load_workpiece
from planners.robot import RobotModel, load_robot
from planners.vector3 import cross3
from surface_finish_env import mjcf
from surface_finish_env.config import (
    TASKS,
    EnvConfig,
    SetupConfig,
    bias_range,
    defaults_table,
    per_axis,
    value_range,
)
from surface_finish_env.force_sensing import (
    GRAVITY_MPS2,
    SecondOrderLowPass,
    compensated_normal_force,
)
from surface_finish_env.planned_task import PlannedTaskData, plan_weave_task, planned_task
from surface_finish_env.removal import (
    RemovalMap,
    RemovalModel,
    accumulate_removal,
    region_depth_cov,
)
from surface_finish_env.task import FinishingTask, spline_task
from surface_finish_env.tool_friction import tool_friction

OBSERVATION_LAYOUT = (
    ("joint_position_rad", 6),
    ("joint_velocity_rad_s", 6),
    ("position_error_path_m", 3),  # pad tip - P̄(s̄_c), in the path frame (tangent, side, normal)
    ("tool_axis_error_path", 3),  # z_tool x z_desired (sin of the angle, axis), path frame
    ("normal_force_N", 1),  # measured: compensated, filtered F/T reading along the tool axis
    ("normal_force_error_N", 1),  # measured - target
    ("path_speed_mps", 1),  # pad tip velocity along the path tangent
    ("progress", 1),  # s̄_c / s̄_end in [0, 1]
    ("previous_action", 6),
)
"""Names and sizes of the observation's blocks, in order."""

OBSERVATION_SLICES: dict[str, slice] = {}
_start = 0
for _name, _size in OBSERVATION_LAYOUT:
    OBSERVATION_SLICES[_name] = slice(_start, _start + _size)
    _start += _size
OBSERVATION_SIZE = _start
del _start, _name, _size

ACTION_SIZE = 6
"""Joint velocity commands, one per arm joint."""


def checked_action(action: Any) -> np.ndarray:
    """``action`` as a (``ACTION_SIZE``,) float array (a single row or column of that size
    too); ``ValueError`` naming the expected shape and the shape or value it got. NaN is
    ``step``'s own error."""
    try:
        array = np.asarray(action, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"action must be {ACTION_SIZE} numbers, shape ({ACTION_SIZE},), "
                         f"got {action!r}") from exc
    if array.squeeze().shape != (ACTION_SIZE,):
        raise ValueError(f"action must have shape ({ACTION_SIZE},) (a joint velocity command "
                         f"per arm joint), got shape {array.shape}")
    return array.reshape(ACTION_SIZE)


def checked_config(config: Any) -> EnvConfig:
    """``config``, or the default ``EnvConfig()`` for None; ``TypeError`` naming ``config``
    and ``EnvConfig`` for anything else (a string, a dict: give fields as keywords)."""
    if config is None:
        return EnvConfig()
    if not isinstance(config, EnvConfig):
        raise TypeError(f"config must be an EnvConfig (or None for the defaults), got "
                        f"{type(config).__name__} {config!r}; give single fields as keyword "
                        "arguments")
    return config


REWARD_TERMS = ("force", "path", "speed", "alignment", "smoothness", "removal_uniformity")
TERMINATION_REASONS = (
    "path_completed", "path_end_uncovered", "left_path", "excessive_force", "lost_contact",
    "joint_limit", "unstable_simulation", "time_limit",
)
"""Every ``info["termination_reason"]`` at an episode's end: ``time_limit`` is the one
truncation, the others terminate; it is ``None`` while the episode runs."""

RESET_OPTIONS = {
    "registration_translation_m": "this episode's part shift (3,) [m] instead of a random draw",
    "registration_rotation_rad": "this episode's part rotation, x-y-z angles (3,) [rad]",
    "pad_stiffness_N_per_m": "this episode's pad stiffness [N/m]",
    "force_bias_N": "this episode's sensor bias [N]",
    "start_offset_m": "this episode's lift of the start pose off the surface [m]",
}
"""Keys ``reset(options=...)`` accepts: exact values for one episode instead of the draws."""

RENDER_CAMERAS = ("overview", mjcf.TOOL_CAMERA)
"""Cameras of the model: the arm and the part (default), or the pad close up."""


class SurfaceFinishEnv(gym.Env):
    """A UR10 (or UR5) with a spinning compliant pad follows a path over a curved part.

    The tool must move along the task's path ``P̄(s̄)`` at the path's constant speed ``v_d``
    while pressing with ``force_target_N`` along the tool axis, which should stay on the
    surface normal. The robot takes joint-velocity commands at ``control_rate_hz``, integrated
    into position targets that PD servos with the URDF effort limits track (a UR joint
    controller's ``speedj``; ``surface_finish_env.mjcf``).

    ## Action space
    ``Box(-1, 1, (6,), float32)``: joint velocity commands normalized by the URDF velocity
    limits, ``qd_cmd = action * velocity_limits`` [rad/s]. Out-of-range actions are clipped;
    NaN or infinite actions raise ``ValueError``.

    ## Observation space
    ``Box(-inf, inf, (28,), float32)``, the blocks of ``OBSERVATION_LAYOUT`` in order: joint
    positions [rad] and velocities [rad/s]; the pad tip's position error to its projection on
    the path, in the path frame (x along the tangent, z along the desired tool axis, i.e. into
    the surface, y = z × x) [m]; the tool-axis error ``z_tool × z_desired`` in the path frame;
    the measured normal force (gravity-compensated F/T sensor along the tool axis, with the
    configured lag, noise and bias, 2nd-order low-pass at ``force_filter_hz``) [N] and its error
    to the target [N]; the pad tip's speed along the path [m/s]; progress ``s̄_c / s̄_end``; the
    previous action. ``OBSERVATION_SLICES`` maps block names to slices.

    ## Rewards
    ``reward = sum of info["reward_<term>"]`` for the terms of ``REWARD_TERMS``, each
    ``-weight * min(x^2, 10)`` with x a normalized error: force (the part's normal force,
    through the sensor's 70 Hz filter but without its noise and bias, - target) / target;
    path: position error / ``path_error_scale_m``; speed: (path speed - v_d) / v_d;
    alignment: tool-axis angle to the true surface normal / ``alignment_scale_rad``;
    smoothness: |action - previous action|; and removal_uniformity (weight 0 by default, not
    clipped): -weight x the step's rise of the removal map's depth CoV over its region, so an
    episode's terms sum to -weight x its final CoV. With ``track_removal`` (or that weight > 0)
    the env accumulates Preston's law over each step's sweep of the pad on the part
    (``surface_finish_env.removal``): ``removal_map``, and ``info["removed_volume_m3"]`` (the
    step's) and ``info["removal_depth_cov"]``.

    ## Starting state
    At rest at ``task.q_start`` (the TCP on the path start, pad just touching the nominal
    surface), lifted by ``start_offset_m`` along the surface normal. With registration error
    the real part is displaced by a translation and rotation drawn uniformly from
    ``[-registration_translation_m, +]`` and ``[-registration_rotation_rad, +]`` per axis at
    reset; if the pad would then start inside the part it is lifted clear. ``reset(options=)``
    takes exact values for one episode instead of the draws: the keys of ``RESET_OPTIONS``.

    ## Episode end
    Terminated with ``info["termination_reason"]`` (``TERMINATION_REASONS``):
    ``path_completed`` (success, ``info["is_success"]``): the reference reached the path's
    end and at least ``completion_contact_fraction`` of the path's length was *finished*,
    i.e. passed in contact with the pad tip within ``completion_path_error_m`` of the path
    (``info["finished_fraction"]``); ``path_end_uncovered``: the end was reached without
    that; ``left_path``: the pad tip more than ``max_path_error_m`` from the path;
    ``excessive_force`` (contact force above ``max_force_N``); ``lost_contact`` (no contact for
    ``max_off_contact_s``); ``joint_limit``; ``unstable_simulation`` (NaN state or a MuJoCo
    warning). Truncated after ``time_limit_s`` (default: 1.5 × the path duration + 10 s),
    reason ``time_limit``. ``info["contact_onset_normal_velocity_mps"]`` is reported at each
    landing: the first contact after ``landing_debounce_s`` off the part.

    ## Arguments
    ``config`` (an ``EnvConfig``: groups setup, sensing, randomization, reward, termination,
    contact, tool) and/or flat keyword overrides of any of its fields
    (``gymnasium.make("SurfaceFinish-v1", workpiece="dome", force_noise_std_N=0.2)``) or whole
    groups (``sensing=SensingConfig(...)``); ``render_mode`` (``"rgb_array"`` or ``"human"``),
    ``width``, ``height`` [px] and ``camera_name`` (``RENDER_CAMERAS``). Defaults:

    {defaults}

    ``env.unwrapped.model`` / ``.data`` are the MuJoCo model and data, ``.dt`` the control
    period, ``.robot`` the Pinocchio model, ``.task`` the task, ``.config`` the settings,
    ``.workpiece`` where the part really is this episode.

    ## Version History
    The version changes when episodes, observations or rewards change meaning, so that a
    result names the rules it was measured under; an older id is not kept (``gym.make`` of it
    names the current one).

    - v1 (2026-12-22): v0 as it ended, under an id of its own: success is
      ``path_completed`` (the end reached *and* ``completion_contact_fraction`` of the path
      finished in contact), the 28-value observation, the reward terms with
      ``removal_uniformity`` (weight 0 by default); MuJoCo held below 4.2, whose heightfield
      contact differs (docs/mujoco.md).
    - v0 (until 2026-12-22): its rules changed under the same id: from 2026-12-16 (commit
      3d9248c) success needed contact on the path (``left_path``, ``path_end_uncovered``;
      before, reaching the end was success), from 2026-12-17 (2e5e929) the removal map and
      its reward term. Figures taken under v0 before those commits are not comparable.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 125}

    def __init__(
        self,
        config: EnvConfig | None = None,
        *,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        camera_name: str = "overview",
        **overrides: Any,
    ) -> None:
        config = checked_config(config).with_overrides(**overrides)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode {render_mode!r} is not supported; valid: "
                             f"{[None, *self.metadata['render_modes']]}")
        if camera_name not in RENDER_CAMERAS:
            raise ValueError(f"unknown camera {camera_name!r}; valid: {list(RENDER_CAMERAS)}")
        if not (int(width) == width > 0 and int(height) == height > 0):
            raise ValueError(f"width and height must be positive integers, got {width} x {height}")
        if render_mode == "human" and not (os.environ.get("DISPLAY")
                                           or os.environ.get("WAYLAND_DISPLAY")):
            raise ValueError("render_mode 'human' needs a display (DISPLAY is not set); use "
                             "'rgb_array' with MUJOCO_GL=egl for headless rendering")
        self.config = config
        t, sensing, rnd, term = config.setup, config.sensing, config.randomization, \
            config.termination
        self.registration_translation_m = per_axis("registration_translation_m",
                                                   rnd.registration_translation_m)
        self.registration_rotation_rad = per_axis("registration_rotation_rad",
                                                  rnd.registration_rotation_rad)
        self.robot: RobotModel = load_robot(t.robot, config.tool)
        self.task = make_task(t, self.robot)
        self.robot.check_configuration(self.task.q_start, "task.q_start")
        self.frame_skip = t.frame_skip
        self.contact = config.contact
        self.model = mjcf.build_model(self.robot, self.task.workpiece, t.physics_timestep_s,
                                      config.contact, mjcf.servo_gains(self.robot,
                                                                       self.task.q_start))
        self.data = mujoco.MjData(self.model)
        self.force_target_N = t.force_target_N
        self.termination = term
        self.time_limit_s = (1.5 * self.task.path.duration_s + 10.0 if term.time_limit_s is None
                             else term.time_limit_s)
        self.force_noise_std_N = sensing.force_noise_std_N
        self.force_bias_range_N = np.array(bias_range(sensing.force_bias_N))
        self.force_sensor_lag_range_s = value_range("force_sensor_lag_s",
                                                    sensing.force_sensor_lag_s)
        self.pad_stiffness_range_N_per_m = rnd.pad_stiffness_range_N_per_m
        self.randomization = rnd
        self.weights = config.reward.weights
        self.path_error_scale_m = config.reward.path_error_scale_m
        self.alignment_scale_rad = config.reward.alignment_scale_rad
        self._track_removal = (config.reward.track_removal
                               or config.reward.removal_uniformity_weight > 0.0)
        self.removal_model = RemovalModel(
            contact_spot_radius_m=config.contact.contact_spot_radius_m,
            spindle_speed_rad_s=config.contact.spindle_speed_rad_s)
        self.removal_map: RemovalMap | None = None  # this episode's, with track_removal
        self.render_mode = render_mode
        self.camera_name = camera_name
        self.width, self.height = int(width), int(height)
        vis = self.model.vis.global_
        vis.offwidth, vis.offheight = max(vis.offwidth, self.width), max(vis.offheight,
                                                                          self.height)
        self._renderer: mujoco.Renderer | None = None
        self._viewer: Any = None

        self.action_space = spaces.Box(-1.0, 1.0, shape=(ACTION_SIZE,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(OBSERVATION_SIZE,),
                                            dtype=np.float32)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}

        m = self.model
        self._velocity_limits = self.robot.velocity_limits.copy()
        self._tool_mass_kg = self.robot.tool.total_mass_kg
        self._tool_weight_N = self._tool_mass_kg * GRAVITY_MPS2
        self._site_sensor = m.site(mjcf.SENSOR_SITE).id
        self._site_tip = m.site(mjcf.PAD_TIP_SITE).id
        self._body_pad = m.body(mjcf.PAD_BODY).id
        self._mocap = m.body_mocapid[m.body(mjcf.WORKPIECE_BODY).id]
        self._pad_joint = m.joint(mjcf.PAD_JOINT).id
        self._force_adr = m.sensor_adr[m.sensor(mjcf.FORCE_SENSOR).id]
        self._q_lower = self.robot.position_lower + 1e-3
        self._q_upper = self.robot.position_upper - 1e-3
        rate = 1.0 / t.physics_timestep_s
        self._filter = SecondOrderLowPass(sensing.force_filter_hz, rate)
        # The same filter on the noise- and bias-free reading: the force the paper reports.
        self._clean_filter = SecondOrderLowPass(sensing.force_filter_hz, rate)
        self.start_offset_m = rnd.start_offset_m
        self.lift_off_at_progress = rnd.lift_off_at_progress
        self.lift_off_duration_s = rnd.lift_off_duration_s
        self._lift_off_speed = rnd.lift_off_height_m / rnd.lift_off_duration_s
        self._warning_counts = self.data.warning.number  # view into mjData
        self._sensor_force = self.data.sensordata[self._force_adr: self._force_adr + 3]
        self._R_world_sensor = self.data.site_xmat[self._site_sensor].reshape(3, 3)
        self._pad_velocity6 = np.zeros(6)
        self._duration_s = self.task.path.duration_s
        self._path_evaluator = PathEvaluator(self.task.path)  # eq. 20 (_update_path_state)
        self._finished_length_per_s_bar = self.task.path.speed_mps / self.task.path.length_m
        self._s_bar: float | None = None  # None until reset

    @property
    def dt(self) -> float:
        """Control period [s]: ``model.opt.timestep * frame_skip``."""
        return self.model.opt.timestep * self.frame_skip

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = _checked_reset_options(options)
        mujoco.mj_resetData(self.model, self.data)
        self._reset_model(options)
        mujoco.mj_forward(self.model, self.data)
        f = compensated_normal_force(self._sensor_force, self._R_world_sensor, self._tool_mass_kg)
        self._clean_filter.reset(f)
        self._filter.reset(f + self._force_bias)
        self._lagged_force = f
        self._lift_off_until = None
        self._s_bar, self._surface = None, None
        self._update_path_state()
        if self.soft_regions:
            self._update_soft_regions()
        self._prev_action = np.zeros(ACTION_SIZE)
        self._time_off_contact = 0.0
        self._normal_force, self._in_contact = self._contact_normal_force()
        self._time_in_flight = 0.0 if self._in_contact else float("inf")
        self._tip_previous = self.data.site_xpos[self._site_tip].copy()
        self._finished_fraction = 0.0
        self._removal_cov = 0.0
        self.removal_map = (RemovalMap.over(self.workpiece, self.removal_model,
                                            self.config.reward.removal_margin_m)
                            if self._track_removal else None)
        obs = self._get_obs()
        info = self._info_base(self._in_contact, self._normal_force)
        if self.removal_map is not None:
            info.update(removed_volume_m3=0.0, removal_depth_cov=0.0)
        return obs, info

    def step(self, action: np.ndarray):
        if self._s_bar is None:
            raise ResetNeeded("call reset() before step()")
        action = checked_action(action)
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action must be finite, got {action}")
        action = np.clip(action, -1.0, 1.0)
        m, d = self.model, self.data
        d.ctrl[:] = action * self._velocity_limits
        if self.lift_off_at_progress is not None:
            self._apply_lift_off_disturbance()
        self._apply_tool_friction()
        onset_velocity = None
        tip = d.site_xpos[self._site_tip]
        h = m.opt.timestep
        for _ in range(self.frame_skip):
            ncon_before = d.ncon
            mujoco.mj_step(m, d)  # site_xpos, ncon: of the state this substep started from
            self._sample_force()  # the F/T sensor runs at the physics rate
            if d.ncon > 0:
                if (ncon_before == 0 and onset_velocity is None
                        and self._time_in_flight >= self.termination.landing_debounce_s):
                    # A landing: the pad tip's velocity along the normal, towards the part,
                    # over the substep before the touch (not the glide's contact flicker).
                    onset_velocity = float((self._tip_previous - tip)
                                           @ self._surface.normal_world / h)
                self._time_in_flight = 0.0
            else:
                self._time_in_flight += h
                self._tip_previous = tip.copy()  # in flight: for the touch-down velocity
        mujoco.mj_kinematics(m, d)
        s_bar_before, tip_before = self._s_bar, self._tip_world
        self._update_path_state()
        if self.soft_regions:
            self._update_soft_regions()
        normal_force, in_contact = self._contact_normal_force()
        self._normal_force, self._in_contact = normal_force, in_contact
        self._time_off_contact = 0.0 if in_contact else self._time_off_contact + self.dt
        if in_contact and self._path_error_m <= self.termination.completion_path_error_m \
                and self._s_bar > s_bar_before:
            self._finished_fraction += (self._s_bar - s_bar_before) \
                * self._finished_length_per_s_bar
        removal_info = self._accumulate_removal(tip_before, normal_force, in_contact)
        reward, reward_info = self._get_reward(action, self._clean_filter.output,
                                               removal_info.get("cov_rise", 0.0))
        reason = self._termination_reason(normal_force)
        terminated = reason is not None
        truncated = not terminated and d.time >= self.time_limit_s - 1e-9
        if truncated:
            reason = "time_limit"
        self._prev_action = action
        obs = self._get_obs()
        info = self._info_base(in_contact, normal_force)
        info.update(reward_info)
        if self.removal_map is not None:
            info.update(removed_volume_m3=removal_info["volume_m3"],
                        removal_depth_cov=self._removal_cov)
        info["termination_reason"] = reason
        info["is_success"] = reason == "path_completed"
        if onset_velocity is not None:
            info["contact_onset_normal_velocity_mps"] = onset_velocity
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """``rgb_array``: an (height, width, 3) uint8 frame from ``camera_name``; ``human``:
        the state shown in MuJoCo's passive viewer."""
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                self._renderer = mujoco.Renderer(self.model, self.height, self.width)
            self._renderer.update_scene(self.data, camera=self.camera_name)
            return self._renderer.render()
        if self.render_mode == "human":
            if self._viewer is None:
                from mujoco import viewer

                self._viewer = viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    # ------------------------------------------------------------------ model state
    def _reset_model(self, options: dict[str, Any]) -> None:
        """Draw the registration error, the sensor bias and the pad stiffness (or take them
        from ``options``), place the arm at the start."""
        rng = self.np_random
        nominal = self.task.workpiece
        # Draws first, in a fixed order, so that an option does not shift the other draws.
        translation = rng.uniform(-1.0, 1.0, 3) * self.registration_translation_m
        rotation = rng.uniform(-1.0, 1.0, 3) * self.registration_rotation_rad
        translation = options.get("registration_translation_m", translation)
        rotation = options.get("registration_rotation_rad", rotation)
        self.workpiece = nominal.displaced(translation, rotation)
        self.data.mocap_pos[self._mocap] = self.workpiece.p_world_workpiece
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, self.workpiece.R_world_workpiece.ravel())
        self.data.mocap_quat[self._mocap] = quat
        self._force_bias = float(options.get("force_bias_N",
                                             rng.uniform(*self.force_bias_range_N)))
        self.force_sensor_lag_s = float(rng.uniform(*self.force_sensor_lag_range_s))
        self._lag_alpha = (1.0 if self.force_sensor_lag_s == 0.0 else 1.0 - math.exp(
            -self.model.opt.timestep / self.force_sensor_lag_s))
        rnd = self.randomization
        if rnd.friction_coefficient_range is not None:
            self._episode_contact = replace(self.contact, friction_coefficient=float(
                rng.uniform(*rnd.friction_coefficient_range)))
        else:
            self._episode_contact = self.contact
        self.soft_regions = self._draw_soft_regions(rng)
        tool = self.robot.tool
        stiffness = tool.pad_stiffness_N_per_m
        if self.pad_stiffness_range_N_per_m is not None:
            stiffness = float(rng.uniform(*self.pad_stiffness_range_N_per_m))
        stiffness = float(options.get("pad_stiffness_N_per_m", stiffness))
        self.pad_stiffness_N_per_m = stiffness
        self._set_contact_stiffness(stiffness)
        q = self._start_configuration(options.get("start_offset_m", self.start_offset_m))
        self.data.qpos[:6] = q
        self.data.act[:6] = q  # the servos' position targets
        self.data.qvel[:] = 0.0
        # The pad at rest on its spring: weight along the slide axis (tool z) / stiffness.
        z_tool_world_z = self.robot.tcp_pose(q).rotation[2, 2]
        self.data.qpos[6] = -tool.pad_mass_kg * GRAVITY_MPS2 * z_tool_world_z / stiffness

    def _draw_soft_regions(self, rng: np.random.Generator) -> list[tuple[float, float, float]]:
        """Softer regions of the part for this episode: (x, y) centres in the surface frame at
        points of the path drawn uniformly along it, and their stiffness factors."""
        rnd = self.randomization
        lo, hi = (int(v) for v in rnd.soft_region_count)
        count = int(rng.integers(lo, hi + 1)) if hi > 0 else 0
        path, nominal = self.task.path, self.task.workpiece
        regions = []
        for _ in range(count):
            s = float(rng.uniform(0.0, path.duration_s))
            x, y = nominal.closest_point(path.position(s)).chord_span_m
            regions.append((float(x), float(y),
                            float(rng.uniform(*rnd.soft_region_stiffness_factor))))
        return regions

    def _set_contact_stiffness(self, stiffness: float) -> None:
        """Pad slide stiffness [N/m] (and its damping for the tool's damping ratio)."""
        tool = self.robot.tool
        self.model.jnt_stiffness[self._pad_joint] = stiffness
        self.model.dof_damping[self.model.jnt_dofadr[self._pad_joint]] = (
            2.0 * tool.pad_damping_ratio * math.sqrt(stiffness * tool.pad_mass_kg))
        self._contact_stiffness = stiffness

    def _update_soft_regions(self) -> None:
        """The contact stiffness under the pad: the pad's in series with the part's, lumped as
        k = k_pad · Π_i (1 - (1 - f_i) exp(-d_i² / r²)), d_i the distance in the surface plane
        from the pad's foot point to region i's centre."""
        x, y = self._surface.chord_span_m.tolist()
        inv_r2 = 1.0 / self.randomization.soft_region_radius_m ** 2
        factor = 1.0
        for cx, cy, f in self.soft_regions:
            d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy)
            factor *= 1.0 - (1.0 - f) * math.exp(-d2 * inv_r2)
        self._set_contact_stiffness(self.pad_stiffness_N_per_m * factor)

    def _start_configuration(self, start_offset_m: float) -> np.ndarray:
        q = np.asarray(self.task.q_start, dtype=float)
        T_start = self.robot.tcp_pose(q)
        normal_nominal = -T_start.rotation[:, 2]  # tool z points into the surface
        clearance = self.workpiece.closest_point(T_start.translation).signed_distance_m
        lift = max(start_offset_m, 5e-4 - clearance if clearance < -1e-6 else 0.0)
        if lift <= 0.0:
            return q.copy()
        target = pin.SE3(T_start.rotation, T_start.translation + lift * normal_nominal)
        return solve_tcp_ik(self.robot, target, q).q

    def _sample_force(self) -> None:
        """One F/T sample, gravity-compensated along the tool axis [N], into both filters:
        with the configured bias and noise (what the robot measures) and without."""
        # compensated_normal_force(), inlined: this runs at every physics step
        f = float(self._sensor_force[2]) - self._tool_weight_N * float(self._R_world_sensor[2, 2])
        self._clean_filter(f)
        if self._lag_alpha < 1.0:
            self._lagged_force += self._lag_alpha * (f - self._lagged_force)  # sensor lag
            f = self._lagged_force
        if self.force_noise_std_N > 0.0:
            f += self.force_noise_std_N * float(self.np_random.standard_normal())
        self._filter(f + self._force_bias)

    def _apply_lift_off_disturbance(self) -> None:
        """Once progress passes ``lift_off_at_progress``, add a joint velocity that lifts the
        TCP along the tool axis, away from the part, for ``lift_off_duration_s``."""
        d = self.data
        if self._lift_off_until is None:
            if self._s_bar / self._duration_s < self.lift_off_at_progress:
                return
            self._lift_off_until = d.time + self.lift_off_duration_s
        if d.time >= self._lift_off_until:
            return
        q = d.qpos[:6]
        J = self.robot.tcp_jacobian_world(q)
        twist = np.concatenate([-self._lift_off_speed * self._z_tool, np.zeros(3)])
        qd = d.ctrl[:6] + np.linalg.solve(J, twist)
        d.ctrl[:6] = np.clip(qd, -self._velocity_limits, self._velocity_limits)

    def _contact_normal_force(self) -> tuple[float, bool]:
        """True pad-blade normal force [N] (sum over contacts) and whether they touch."""
        d = self.data
        if d.ncon == 0:
            return 0.0, False
        # Only the pad and the blade collide (all other geoms have contype 0) and their
        # contacts are frictionless (condim 1): each active contact has one constraint row,
        # whose force is the normal force along the contact frame's first axis. A heightfield
        # gives several contacts on neighbouring prisms with slightly different normals: the
        # normal force is their vector sum projected on the surface model's normal.
        address = d.contact.efc_address
        active = address >= 0
        if not active.any():
            return 0.0, False
        force_world = d.efc_force[address[active]] @ d.contact.frame[active, :3]
        return abs(float(force_world @ self._surface.normal_world)), True

    def _apply_tool_friction(self) -> None:
        """Friction of the spinning pad (``tool_friction``), held over the control period."""
        d = self.data
        d.xfrc_applied[self._body_pad] = 0.0
        normal_force, touching = self._normal_force, self._in_contact  # at the current state
        if not touching or normal_force <= 0.0:
            return
        n_world = self._surface.normal_world
        v = self._pad_velocity6[3:]  # from _update_path_state, same instant
        force, torque_axis = tool_friction(
            v - (v @ n_world) * n_world, normal_force, self._episode_contact)
        d.xfrc_applied[self._body_pad, :3] = force
        lever = self._tip_world - d.xipos[self._body_pad]
        d.xfrc_applied[self._body_pad, 3:] = cross3(lever, force) + torque_axis * self._z_tool

    # ------------------------------------------------------------------ task quantities
    def _update_path_state(self) -> None:
        """Projection of the pad tip on the path and on the real surface, path frame, speed.

        Plain-float arithmetic on 3-vectors: numpy's per-call overhead would cost more than
        the physics here.
        """
        d = self.data
        tip = d.site_xpos[self._site_tip].copy()
        guess = None if self._surface is None else self._surface.chord_span_m
        self._surface = self.workpiece.closest_point(tip, guess)
        # Eq. 20, the controllers' projection with the same window (PROJECTION_WINDOW_M), from
        # the s̄_c of the last step (the whole path at reset).
        ev = self._path_evaluator
        self._s_bar, p = ev.sample_floats(project_onto_path(ev, tip, self._s_bar))
        nx, ny, nz = self._surface.normal_world.tolist()
        ax, ay, az = ((-nx, -ny, -nz) if not ev.has_tool_axis
                      else ev.tool_axis_floats(self._s_bar))
        tx, ty, tz = p[3], p[4], p[5]  # dP̄/ds̄: along the tangent, normalized below
        # Path frame: x along the tangent, z along the desired tool axis, y = z × x.
        sx, sy, sz = ay * tz - az * ty, az * tx - ax * tz, ax * ty - ay * tx
        inv = 1.0 / math.sqrt(sx * sx + sy * sy + sz * sz)
        sx, sy, sz = sx * inv, sy * inv, sz * inv
        tx, ty, tz = sy * az - sz * ay, sz * ax - sx * az, sx * ay - sy * ax
        px, py, pz = tip.tolist()
        ex, ey, ez = px - p[0], py - p[1], pz - p[2]
        self._tip_world = tip  # a fresh copy each step: safe to hand out in info
        self._error_path = np.array([ex * tx + ey * ty + ez * tz, ex * sx + ey * sy + ez * sz,
                                     ex * ax + ey * ay + ez * az])
        self._path_error_m = math.sqrt(ex * ex + ey * ey + ez * ez)
        R = self._R_world_sensor
        zx, zy, zz = float(R[0, 2]), float(R[1, 2]), float(R[2, 2])
        self._z_tool = np.array([zx, zy, zz])
        cx, cy, cz = zy * az - zz * ay, zz * ax - zx * az, zx * ay - zy * ax  # z_tool × axis
        self._axis_error_path = np.array([cx * tx + cy * ty + cz * tz,
                                          cx * sx + cy * sy + cz * sz,
                                          cx * ax + cy * ay + cz * az])
        mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_SITE, self._site_tip,
                                 self._pad_velocity6, 0)
        vx, vy, vz = self._pad_velocity6[3:].tolist()
        self._path_speed = vx * tx + vy * ty + vz * tz
        cos_axis = -(zx * nx + zy * ny + zz * nz)
        self._tool_axis_error_rad = math.acos(min(1.0, max(-1.0, cos_axis)))

    def _get_obs(self) -> np.ndarray:
        d = self.data
        f = self._filter.output
        return np.concatenate([
            d.qpos[:6], d.qvel[:6], self._error_path, self._axis_error_path,
            [f, f - self.force_target_N, self._path_speed, self._s_bar / self._duration_s],
            self._prev_action,
        ]).astype(np.float32)

    def _accumulate_removal(self, tip_before: np.ndarray, normal_force: float,
                            in_contact: bool) -> dict[str, float]:
        """Preston's law over this control step's sweep of the pad (``removal.py``): the
        volume it removed [m³] and the rise of the region's depth CoV."""
        if self.removal_map is None:
            return {}
        before = self.removal_map.removed_volume_m3
        accumulate_removal(self.removal_map, self.workpiece,
                           np.stack([tip_before, self._tip_world]), np.array([normal_force]),
                           np.array([in_contact]), self.dt)
        cov = region_depth_cov(self.removal_map)
        rise, self._removal_cov = cov - self._removal_cov, cov
        return {"volume_m3": self.removal_map.removed_volume_m3 - before, "cov_rise": rise}

    def _get_reward(self, action: np.ndarray, normal_force: float,
                    removal_cov_rise: float = 0.0) -> tuple[float, dict]:
        v_d = self.task.path.speed_mps
        errors = {
            "force": (normal_force - self.force_target_N) / self.force_target_N,
            "path": self._path_error_m / self.path_error_scale_m,
            "speed": (self._path_speed - v_d) / v_d,
            "alignment": self._tool_axis_error_rad / self.alignment_scale_rad,
            "smoothness": math.sqrt(float(np.dot(action - self._prev_action,
                                                 action - self._prev_action))),
        }
        info = {f"reward_{k}": -self.weights[k] * min(e * e, 10.0) for k, e in errors.items()}
        # telescoping: an episode's terms sum to -weight x the final CoV (not clipped)
        info["reward_removal_uniformity"] = -self.weights["removal_uniformity"] * removal_cov_rise
        return sum(info.values()), info

    def _termination_reason(self, normal_force: float) -> str | None:
        d = self.data
        if self._warning_counts.any() or not math.isfinite(d.qvel.sum()):
            return "unstable_simulation"
        term = self.termination
        if self._s_bar >= self._duration_s - 0.5 * self.dt:
            if self._finished_fraction >= term.completion_contact_fraction:
                return "path_completed"
            return "path_end_uncovered"
        if self._path_error_m > term.max_path_error_m:
            return "left_path"
        if normal_force > term.max_force_N:
            return "excessive_force"
        if self._time_off_contact >= term.max_off_contact_s:
            return "lost_contact"
        q = d.qpos[:6]
        if ((q <= self._q_lower) | (q >= self._q_upper)).any():
            return "joint_limit"
        return None

    def _info_base(self, in_contact: bool, normal_force: float) -> dict:
        return {
            "normal_force_N": float(normal_force),
            "measured_normal_force_N": float(self._filter.output),
            "filtered_normal_force_N": float(self._clean_filter.output),
            "path_error_m": self._path_error_m,
            "speed_mps": self._path_speed,
            "progress": self._s_bar / self._duration_s,
            "scaled_arc_length_s": self._s_bar,
            "in_contact": bool(in_contact),
            "tool_axis_error_rad": self._tool_axis_error_rad,
            "finished_fraction": self._finished_fraction,
            "contact_stiffness_N_per_m": self._contact_stiffness,
            "time_s": float(self.data.time),
            "pad_tip_world_m": self._tip_world,
        }


def make_task(config: SetupConfig, robot: RobotModel) -> FinishingTask:
    """The ``FinishingTask`` of ``config`` for ``robot``: ``config.task`` as given, a saved
    plan (.npz), or one of ``TASKS`` on ``config.workpiece`` (planned on the fly, then cached,
    for a part other than the shipped blade plan's)."""
    if isinstance(config.task, FinishingTask):
        return config.task
    workpiece = resolve_workpiece(config)
    if isinstance(config.task, (str, Path)) and str(config.task).endswith(".npz"):
        return PlannedTaskData.load(config.task).task(workpiece=workpiece)
    if config.task == "waypoint-curve":
        return spline_task(robot, config.path_speed_mps, workpiece=workpiece)
    if config.task in ("planned", "planned-waypoint-curve"):
        source = None if config.task == "planned" else "waypoint-curve"  # None: the plan's
        if _is_shipped_blade(config):
            return planned_task(robot.name, source)
        return plan_weave_task(robot, workpiece)[0].task(source, workpiece=workpiece)
    raise ValueError(f"unknown task {config.task!r}; valid tasks: {list(TASKS)}, a saved plan "
                     "(.npz) or a FinishingTask")


def resolve_workpiece(config: SetupConfig) -> Workpiece:
    """The nominal part of ``config``: a ``Workpiece`` as given, a built-in part, or a file
    (``planners.parts.load_workpiece``), at ``config.placement`` (default: the robot's)."""
    if isinstance(config.workpiece, Workpiece):
        check_robot_reach(config.workpiece, config.robot)
        return config.workpiece
    return load_workpiece(config.workpiece, config.placement, units=config.units,
                          approach=config.approach, robot_name=config.robot,
                          grid_spacing_m=config.grid_spacing_m)


def _is_shipped_blade(config: SetupConfig) -> bool:
    return (config.workpiece == "blade" and config.approach == (0.0, 0.0, 1.0)
            and (config.placement is None or tuple(config.placement) in (
                default_placement(config.robot), (*default_placement(config.robot), 0, 0, 0))))


def _checked_reset_options(options: dict[str, Any] | None) -> dict[str, Any]:
    """``reset`` options as validated values; ``ValueError`` naming the valid keys."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"reset options must be a dict, got {type(options).__name__}")
    unknown = set(options) - set(RESET_OPTIONS)
    if unknown:
        raise ValueError(f"unknown reset options {sorted(unknown)}; valid: "
                         + "; ".join(f"{k}: {v}" for k, v in RESET_OPTIONS.items()))
    out: dict[str, Any] = {}
    for key, value in options.items():
        if key.startswith("registration"):
            arr = np.asarray(value, dtype=float)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"reset option {key} must be 3 finite numbers, got {value!r}")
            out[key] = arr
        else:
            v = float(value)
            if not math.isfinite(v) or (key != "force_bias_N" and v < 0.0) or (
                    key == "pad_stiffness_N_per_m" and v == 0.0):
                raise ValueError(f"reset option {key} = {value!r} is out of range")
            out[key] = v
    return out


SurfaceFinishEnv.__doc__ = (SurfaceFinishEnv.__doc__ or "").replace(
    "{defaults}", defaults_table().replace("\n", "\n    "))
