"""Residual RL on top of a model-based controller: the wrapper, the policy, saving and loading.

The agent does not command the robot directly: it corrects the base controller's command
(``reference_policy`` by default, or ``naive_policy``) in the tool frame.

## Residual action
``Box(-1, 1, (7,), float32)``, ``RESIDUAL_ACTION_LAYOUT``, each entry times its scale of
``ResidualSettings``, a scale of 0 switching a channel off:

- ``force_offset``: a_0 · ``force_scale_N`` [N] is the target of Δf, the offset added to the
  force setpoint; Δf follows it through a first-order low-pass of ``force_offset_time_constant_s``
  (a setpoint moves slower than the force loop; the policy's step-to-step jitter would otherwise
  become force ripple; 0: no filter). Δf is applied by subtracting it from the force reading the
  base controller gets from the observation, so the controller presses until reading = f_d + Δf
  (its integrator holds the new setpoint). It acts from the next control step on (the base
  command of this step has been computed when the agent acts: it is part of the agent's
  observation). Contact detection keeps the (tared) reading (> 1 N).
- ``tool_linear_velocity``, ``tool_angular_velocity``: a twist ΔV = [v; ω] in the TCP (tool)
  frame, v_z = a_3 · ``normal_scale_mps`` along the tool axis (a faster normal loop than the
  base's where the contact is softer or stiffer than it is tuned for), v_x, v_y =
  a_1:3 · ``linear_scale_mps`` across it and ω = a_4:7 · ``angular_scale_rad_s``, through a
  first-order low-pass of ``twist_time_constant_s`` (smooth motion), mapped to joint
  velocities through the tool Jacobian at the observed q: Δq̇ = J_t(q)⁻¹ ΔV (damped near
  singularities as the controller does), added to the base command.

The env action is ``clip(base_action + Δq̇ / velocity_limits, -1, 1)``. A zero residual is the
base controller exactly (tested bitwise). While the base tares its sensor (the first
``baselines.policies.TARE_S`` of a task that starts off the part) the residual is ignored: the
tool holds still.

## Agent observation
``Box(-inf, inf, (45,), float32)``, ``AGENT_OBSERVATION_LAYOUT``: the env observation (28,
``OBSERVATION_LAYOUT``; its force is the raw sensor reading), the base controller's normalized
joint-velocity command for this step (6), the force offset Δf (/ ``force_scale_N``) and the
normal velocity of the twist (/ ``normal_scale_mps``) it was computed with (the filters'
states), the last ``FORCE_ERROR_HISTORY`` tared force errors (reading - sensor zero - f_d [N],
newest first) and the path's curvature at the reference |P̄''| / v_d² [1/m]. With these a
model-free correction can see how the contact responds to the base's command this episode
(stiffness, lag) and where the path bends.

## Reward
The env's reward plus two documented shaping terms: ``reward_force_shaping =
(force_reward_scale - 1) · reward_force`` (the env's force term scaled: with the default
weights a 1 N force error costs 0.01 per step while the registration error's path term, which
the agent can hardly change, costs ~1, so the force signal drowns without it) and
``reward_residual = -residual_penalty · |a|²``; ``force_reward_scale = 1`` and
``residual_penalty = 0`` give the env's reward exactly. ``info`` also
carries ``return_<term>``: each reward term summed over the episode so far (what
``Monitor(info_keywords=...)`` logs at episode end).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from baselines.policies import naive_policy, reference_policy
from planners.controller import ControllerGains
from planners.controller.joint_velocity import damped_inverse_solve
from planners.controller.tcp_state import tcp_state
from surface_finish_env.env import (
    ACTION_SIZE,
    OBSERVATION_SIZE,
    OBSERVATION_SLICES,
    REWARD_TERMS,
    SurfaceFinishEnv,
)
from surface_finish_env.scenarios import make_scenario_env

BASE_POLICIES = ("reference", "naive")
RESIDUAL_ACTION_LAYOUT = (("force_offset", 1), ("tool_linear_velocity", 3),
                          ("tool_angular_velocity", 3))
"""Names and sizes of the residual action's blocks, in order."""
RESIDUAL_ACTION_SIZE = sum(size for _, size in RESIDUAL_ACTION_LAYOUT)
TWIST_SIZE = sum(size for name, size in RESIDUAL_ACTION_LAYOUT if name.startswith("tool_"))
"""The tool twist [v; ω] the residual commands (the action's velocity blocks)."""
FORCE_ERROR_HISTORY = 8
"""Steps of (tared) force error the agent sees, newest first: 64 ms at 125 Hz, a few force-loop
time constants of the stiffest pad."""
AGENT_OBSERVATION_LAYOUT = (("env_observation", OBSERVATION_SIZE), ("base_action", ACTION_SIZE),
                            ("force_offset", 1), ("normal_velocity_residual", 1),
                            ("force_error_history", FORCE_ERROR_HISTORY),
                            ("path_curvature", 1))
"""Names and sizes of the agent observation's blocks, in order."""
AGENT_OBSERVATION_SLICES: dict[str, slice] = {}
for _name, _size in AGENT_OBSERVATION_LAYOUT:
    _start = sum(s.stop - s.start for s in AGENT_OBSERVATION_SLICES.values())
    AGENT_OBSERVATION_SLICES[_name] = slice(_start, _start + _size)
AGENT_OBSERVATION_SIZE = sum(size for _, size in AGENT_OBSERVATION_LAYOUT)
del _name, _size, _start
RESIDUAL_REWARD_TERMS = (*REWARD_TERMS, "force_shaping", "residual")

_Q = OBSERVATION_SLICES["joint_position_rad"]
_FORCE = OBSERVATION_SLICES["normal_force_N"]
_PROGRESS = OBSERVATION_SLICES["progress"]


@dataclass(frozen=True)
class ResidualSettings:
    """What the residual agent may change, and by how much at full action (SI units)."""

    base: str = field(default="reference", metadata={
        "doc": "base controller: reference | naive"})
    force_scale_N: float = field(default=2.0, metadata={
        "doc": "force setpoint offset at full residual [N]"})
    # at 0.1 s the policy's step-to-step changes became force ripple; 0.3 s with gamma 0.99
    # did best (measured: docs/residual.md, "Figures formerly in the code", bench_residual.py)
    force_offset_time_constant_s: float = field(default=0.3, metadata={
        "doc": "low-pass of the force offset towards the agent's target [s]"})
    normal_scale_mps: float = field(default=0.0, metadata={
        "doc": "velocity along the tool axis at full residual [m/s] (0: off; e.g. 0.01)"})
    linear_scale_mps: float = field(default=0.0, metadata={
        "doc": "tool-frame velocity across the tool axis at full residual [m/s] (0: off)"})
    angular_scale_rad_s: float = field(default=0.0, metadata={
        "doc": "tool-frame angular velocity at full residual [rad/s] (0: off; e.g. 0.05)"})
    # with the env's default weights a 1 N force error costs 0.01 per step while the
    # registration error's path term, which the agent can hardly change, costs ~1
    force_reward_scale: float = field(default=25.0, metadata={
        "doc": "reward shaping: the env's force term times this (1: the env reward)"})
    residual_penalty: float = field(default=0.0, metadata={
        "doc": "weight of -|a|^2 in the reward (0: none)"})
    twist_time_constant_s: float = field(default=0.02, metadata={
        "doc": "low-pass of the tool twist towards the agent's target [s] (smooth motion)"})

    def __post_init__(self) -> None:
        if self.base not in BASE_POLICIES:
            raise ValueError(f"unknown base policy {self.base!r}; valid: {list(BASE_POLICIES)}")
        for name in ("force_scale_N", "force_offset_time_constant_s", "normal_scale_mps",
                     "linear_scale_mps", "angular_scale_rad_s", "force_reward_scale",
                     "residual_penalty", "twist_time_constant_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")

    @property
    def twist_scale(self) -> np.ndarray:
        """Per-component scale of the tool twist [v; ω] (6,) [m/s, rad/s], tool frame: v_x, v_y
        across the tool axis, v_z along it."""
        lin, ang = self.linear_scale_mps, self.angular_scale_rad_s
        return np.array([lin, lin, self.normal_scale_mps, ang, ang, ang])


def make_base_policy(env: SurfaceFinishEnv, base: str):
    """The base controller ``base`` (one of ``BASE_POLICIES``) on ``env``."""
    if base not in BASE_POLICIES:
        raise ValueError(f"unknown base policy {base!r}; valid: {list(BASE_POLICIES)}")
    return reference_policy(env) if base == "reference" else naive_policy(env)


class ResidualComposer:
    """Adds a residual action to the base controller's command, one env at a time.

    The state is the base controller's and the force offset of the last residual; the same
    object drives the training wrapper and the loaded policy, so both compute the same actions.
    Call ``start(obs)`` after ``env.reset``, then per step ``compose(residual)`` -> env action
    and ``advance(next_obs)`` -> next agent observation.
    """

    def __init__(self, env: SurfaceFinishEnv, settings: ResidualSettings) -> None:
        self.settings = settings
        self.robot = env.robot
        self.path = env.task.path
        self.force_target_N = env.force_target_N
        self.base = make_base_policy(env, settings.base)
        self._data = env.robot.new_data()
        self._limits = np.asarray(env.robot.velocity_limits, dtype=float)
        self._offset_alpha = _low_pass_alpha(env.dt, settings.force_offset_time_constant_s)
        self._twist_alpha = _low_pass_alpha(env.dt, settings.twist_time_constant_s)
        gains = ControllerGains()
        self._sigma_threshold, self._damping_max = gains.sigma_threshold, gains.damping_max
        self._q = np.zeros(ACTION_SIZE)
        self.base_action = np.zeros(ACTION_SIZE, dtype=np.float32)
        self.force_offset_N = 0.0
        self.twist_tool = np.zeros(TWIST_SIZE)
        self._errors = np.zeros(FORCE_ERROR_HISTORY)

    def start(self, observation: np.ndarray) -> np.ndarray:
        """New episode at ``observation`` (env obs): reset the base, zero the residual's state;
        agent obs."""
        self.force_offset_N = 0.0
        self.twist_tool = np.zeros(TWIST_SIZE)
        self._errors = np.zeros(FORCE_ERROR_HISTORY)
        return self._observe(observation, episode_start=True)

    def advance(self, observation: np.ndarray) -> np.ndarray:
        """Next step at ``observation``: the base command with the current Δf; agent obs."""
        return self._observe(observation, episode_start=False)

    @property
    def base_is_taring(self) -> bool:
        """Whether the base policy holds still for its sensor tare this step."""
        return bool(self.base.last_commands) and self.base.last_commands[0] is None

    def compose(self, residual: np.ndarray) -> np.ndarray:
        """Env action (6,) float32 for this step from the residual (7,) in [-1, 1] (clipped):
        the base command plus the low-passed twist through J_t⁻¹; sets the force offset for
        the next step. While the base tares its sensor the residual is ignored."""
        r = np.clip(np.asarray(residual, dtype=float).reshape(RESIDUAL_ACTION_SIZE), -1.0, 1.0)
        if not np.all(np.isfinite(r)):
            raise ValueError(f"residual action must be finite, got {residual}")
        action = self.base_action.astype(float)
        if self.base_is_taring:
            return np.clip(action, -1.0, 1.0).astype(np.float32)
        s = self.settings
        self.twist_tool += self._twist_alpha * (r[1:] * s.twist_scale - self.twist_tool)
        if np.any(self.twist_tool != 0.0):
            jacobian = tcp_state(self.robot, self._data, self._q).jacobian_tool
            qd, _, _ = damped_inverse_solve(jacobian, self.twist_tool, self._sigma_threshold,
                                            self._damping_max)
            action = action + qd / self._limits
        target = float(r[0] * s.force_scale_N)
        self.force_offset_N += self._offset_alpha * (target - self.force_offset_N)
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def _observe(self, observation: np.ndarray, episode_start: bool) -> np.ndarray:
        obs = np.asarray(observation, dtype=np.float32).reshape(OBSERVATION_SIZE)
        self._q = obs[_Q].astype(float)
        if np.all(np.isfinite(obs)):
            reading = obs.astype(float)  # the float64 values the controller would read
            action, _ = self.base.predict(reading, episode_start=np.array([episode_start]),
                                          force_offset_N=self.force_offset_N)
            self.base_action = np.asarray(action, dtype=np.float32)
            tared = float(reading[_FORCE][0]) - self.base.sensor_zero_N(0)
            self._errors = np.roll(self._errors, 1)
            self._errors[0] = tared - self.force_target_N
        else:  # a diverged simulation's last observation: nothing to control
            self.base_action = np.zeros(ACTION_SIZE, dtype=np.float32)
        s = self.settings
        offset = self.force_offset_N / s.force_scale_N if s.force_scale_N > 0.0 else 0.0
        normal = self.twist_tool[2] / s.normal_scale_mps if s.normal_scale_mps > 0.0 else 0.0
        s_bar = float(obs[_PROGRESS][0]) * self.path.duration_s
        curvature = float(np.linalg.norm(self.path.tangent_derivative(s_bar))) \
            / self.path.speed_mps ** 2
        return np.concatenate([obs, self.base_action, [offset, normal], self._errors,
                               [curvature]]).astype(np.float32)


def _low_pass_alpha(dt: float, time_constant_s: float) -> float:
    """Per-step gain of a first-order low-pass (1: no filter)."""
    return 1.0 if time_constant_s == 0.0 else 1.0 - float(np.exp(-dt / time_constant_s))


class ResidualEnv(gym.Wrapper):
    """``SurfaceFinishEnv`` whose action is a residual on a base controller (module docstring).

    Observation ``Box(-inf, inf, (45,))``, action ``Box(-1, 1, (7,))``; the reward is the
    env's plus the shaping terms (0 by default). ``info`` adds ``reward_force_shaping``,
    ``reward_residual``,
    ``return_<term>`` (episode sums of the reward terms), ``force_offset_N`` (Δf used for the
    base command of the next step) and ``env_action`` (what the env was given).
    """

    def __init__(self, env: SurfaceFinishEnv,
                 settings: ResidualSettings = ResidualSettings()) -> None:  # noqa: B008
        if not isinstance(env.unwrapped, SurfaceFinishEnv):
            raise ValueError(f"ResidualEnv wraps a SurfaceFinishEnv, got {type(env.unwrapped)}")
        super().__init__(env)
        self.settings = settings
        self.composer = ResidualComposer(env.unwrapped, settings)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(RESIDUAL_ACTION_SIZE,),
                                       dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(AGENT_OBSERVATION_SIZE,),
                                            dtype=np.float32)
        self._returns = dict.fromkeys(RESIDUAL_REWARD_TERMS, 0.0)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._returns = dict.fromkeys(RESIDUAL_REWARD_TERMS, 0.0)
        return self.composer.start(obs), info

    def step(self, action: np.ndarray):
        residual = np.asarray(action, dtype=float).reshape(RESIDUAL_ACTION_SIZE)
        env_action = self.composer.compose(residual)
        obs, reward, terminated, truncated, info = self.env.step(env_action)
        clipped = np.clip(residual, -1.0, 1.0)
        s = self.settings
        info["reward_force_shaping"] = (s.force_reward_scale - 1.0) * info["reward_force"]
        info["reward_residual"] = -s.residual_penalty * float(clipped @ clipped)
        reward = reward + info["reward_force_shaping"] + info["reward_residual"]
        for term in RESIDUAL_REWARD_TERMS:
            self._returns[term] += info[f"reward_{term}"]
            info[f"return_{term}"] = self._returns[term]
        info["force_offset_N"] = self.composer.force_offset_N
        info["env_action"] = env_action
        return self.composer.advance(obs), reward, terminated, truncated, info


def make_residual_env(scenario: str, settings: ResidualSettings = ResidualSettings(),  # noqa: B008
                      **env_options: Any) -> ResidualEnv:
    """``ResidualEnv`` on the env of ``scenario`` with ``env_options`` (picklable factory)."""
    return ResidualEnv(make_scenario_env(scenario, **env_options), settings)


class ResidualPolicy:
    """A trained residual agent + its base controller as one policy on the plain env.

    ``predict(obs, state, episode_start, deterministic)`` takes the env observation (28,) of
    one env and returns the full env action (6,) (base + residual), as ``evaluate_episodes``
    expects. ``model`` is an SB3 model; ``normalizer`` its ``VecNormalize`` (or None).
    """

    def __init__(self, env: SurfaceFinishEnv, model: Any, settings: ResidualSettings,
                 normalizer: Any = None) -> None:
        self.model = model
        self.normalizer = normalizer
        self.settings = settings
        self.composer = ResidualComposer(env, settings)
        self.last_residual = np.zeros(RESIDUAL_ACTION_SIZE, dtype=np.float32)

    def agent_action(self, agent_observation: np.ndarray, deterministic: bool = True):
        """The model's residual (7,) for an agent observation (45,)."""
        obs = agent_observation[None]
        if self.normalizer is not None:
            obs = self.normalizer.normalize_obs(obs)
        action, _ = self.model.predict(obs, deterministic=deterministic)
        return np.asarray(action, dtype=np.float32).reshape(RESIDUAL_ACTION_SIZE)

    def predict(self, observation: np.ndarray, state: Any = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation)
        if obs.size != OBSERVATION_SIZE:
            raise ValueError(f"ResidualPolicy takes one env observation ({OBSERVATION_SIZE},), "
                             f"got shape {obs.shape}")
        start = episode_start is None or bool(np.asarray(episode_start).reshape(-1)[0])
        agent_obs = (self.composer.start(obs) if start else self.composer.advance(obs))
        self.last_residual = self.agent_action(agent_obs, deterministic)
        action = self.composer.compose(self.last_residual)
        return (action[None] if obs.ndim == 2 else action), state
