"""The paper's controller (and the naive controller) as policies with SB3's predict protocol.

``policy.predict(obs, state, episode_start, deterministic) -> (action, state)``, as
``stable_baselines3.common.evaluation.evaluate_policy`` expects. The controllers are stateful
(integrators, arc length travelled): they reset where ``episode_start`` is true, so one
policy serves a single env or a vectorized one (one controller per env index).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from planners.controller import (
    ControllerGains,
    NaiveController,
    PathFollowingController,
)
from surface_finish_env.env import OBSERVATION_SLICES, SurfaceFinishEnv

_Q = OBSERVATION_SLICES["joint_position_rad"]
_FORCE = OBSERVATION_SLICES["normal_force_N"]


TARE_S = 0.1
"""Free-air sensor tare before touching down [s]: the reading averaged over this time is the
sensor's zero (the tool holds still meanwhile)."""
TARE_MIN_START_OFFSET_M = 1e-3
"""A task that starts at least this far off the part is tared by default [m]."""


class ControllerPolicy:
    """Maps the env observation to the env action through a model-based controller.

    The controller sees what a real cell would: joint positions and the filtered,
    weight-compensated force sensor reading from the observation; contact is declared when
    that reading exceeds ``contact_threshold_N``. Its joint-velocity command [rad/s] is
    normalized by the velocity limits into the env's action. With ``tare_s`` > 0 the episode
    begins with a tare: the tool holds still for ``tare_s`` in free air, the mean reading is
    taken as the sensor's zero and subtracted from then on (a constant bias is removed; the
    episode must start off the part).
    """

    def __init__(self, make_controller: Callable[[], Any], velocity_limits: np.ndarray,
                 dt: float, contact_threshold_N: float = 1.0, tare_s: float = 0.0) -> None:
        if not (np.isfinite(tare_s) and tare_s >= 0.0):
            raise ValueError(f"tare_s must be a finite number >= 0, got {tare_s}")
        self._make_controller = make_controller
        self._velocity_limits = np.asarray(velocity_limits, dtype=float)
        self.dt = float(dt)
        self.contact_threshold_N = float(contact_threshold_N)
        self.tare_steps = int(round(tare_s / self.dt))
        self._controllers: list[Any] = []
        self._tares: list[_Tare] = []
        self.last_commands: list[Any] = []

    def reset(self) -> None:
        """Forget all controller state; the next call starts new episodes."""
        self._controllers = []
        self._tares = []

    def sensor_zero_N(self, index: int = 0) -> float:
        """The tare of env ``index`` this episode [N] (0 before and without a tare)."""
        return self._tares[index].zero_N if index < len(self._tares) else 0.0

    def predict(
        self, observation: np.ndarray, state: Any = None,
        episode_start: np.ndarray | None = None, deterministic: bool = True,
        force_offset_N: float = 0.0,
    ) -> tuple[np.ndarray, Any]:
        """SB3's protocol. ``force_offset_N`` [N] shifts the force setpoint (the controller
        regulates the reading minus the offset to f_d); contact detection keeps using the
        (tared) reading. A residual agent acts through it."""
        obs = np.asarray(observation, dtype=float)
        batched = obs.ndim == 2
        obs = obs.reshape(-1, obs.shape[-1])
        n = obs.shape[0]
        # sb3-contrib's recurrent protocol: None means "not a start"; a controller starts on
        # its first call and wherever episode_start is true.
        starts = (np.zeros(n, dtype=bool) if episode_start is None
                  else np.broadcast_to(np.asarray(episode_start, dtype=bool), (n,)))
        while len(self._controllers) < n:
            self._controllers.append(None)
            self._tares.append(_Tare(self.tare_steps))
        actions = np.zeros((n, 6), dtype=np.float32)
        self.last_commands = []
        for i in range(n):
            q = obs[i, _Q]
            if starts[i] or self._controllers[i] is None:
                self._controllers[i] = self._controllers[i] or self._make_controller()
                self._controllers[i].reset(q)
                self._tares[i].reset()
            reading = float(obs[i, _FORCE][0])
            if self._tares[i].update(reading):  # still taring: hold still
                self.last_commands.append(None)
                continue
            force = reading - self._tares[i].zero_N
            command = self._controllers[i].command(q, force - force_offset_N,
                                                   force > self.contact_threshold_N, self.dt)
            self.last_commands.append(command)
            actions[i] = np.clip(command.joint_velocity / self._velocity_limits, -1.0, 1.0)
        return (actions if batched else actions[0]), state


class _Tare:
    """The sensor's zero from the first ``steps`` readings of an episode."""

    def __init__(self, steps: int) -> None:
        self.steps = steps
        self.reset()

    def reset(self) -> None:
        self.count, self.total, self.zero_N = 0, 0.0, 0.0

    def update(self, reading: float) -> bool:
        """Take a reading; True while the tare is still running."""
        if self.count >= self.steps:
            return False
        self.total += reading
        self.count += 1
        if self.count == self.steps:
            self.zero_N = self.total / self.steps
        return True


def default_tare_s(env: SurfaceFinishEnv) -> float:
    """``TARE_S`` where the task starts off the part (``start_offset_m`` at least
    ``TARE_MIN_START_OFFSET_M``), else 0: a tool that starts on the part cannot be tared."""
    return TARE_S if env.start_offset_m >= TARE_MIN_START_OFFSET_M else 0.0


def reference_policy(env: gym.Env, gains: ControllerGains | None = None,
                     hold_tool_axis: bool = True, tare_s: float | None = None) -> ControllerPolicy:
    """The paper's converging-path + impedance controller on ``env``'s task (``env`` may be
    wrapped: the task is read from ``env.unwrapped``). ``gains`` None: the force loop tuned
    for the env's robot (``ControllerGains.tuned``; the paper's loop:
    ``ControllerGains.paper()``). ``tare_s`` None: ``default_tare_s``."""
    env = _surface_finish_env(env)
    robot, path = env.robot, env.task.path
    gains = ControllerGains.tuned(robot.name) if gains is None else gains

    def make() -> PathFollowingController:
        return PathFollowingController(robot, path, gains, env.force_target_N, hold_tool_axis)

    return ControllerPolicy(make, robot.velocity_limits, env.dt,
                            tare_s=default_tare_s(env) if tare_s is None else tare_s)


def naive_policy(env: gym.Env, gains: ControllerGains | None = None,
                 tare_s: float | None = None) -> ControllerPolicy:
    """Nearest-point proportional tracking with the same force loop, no converging path
    (``env`` may be wrapped; ``gains`` and ``tare_s`` as ``reference_policy``)."""
    env = _surface_finish_env(env)
    robot, path = env.robot, env.task.path
    gains = ControllerGains.tuned(robot.name) if gains is None else gains

    def make() -> NaiveController:
        return NaiveController(robot, path, gains, env.force_target_N)

    return ControllerPolicy(make, robot.velocity_limits, env.dt,
                            tare_s=default_tare_s(env) if tare_s is None else tare_s)


def _surface_finish_env(env: gym.Env) -> SurfaceFinishEnv:
    """The ``SurfaceFinishEnv`` under any wrappers; ``TypeError`` naming what was given."""
    inner = getattr(env, "unwrapped", env)
    if not isinstance(inner, SurfaceFinishEnv):
        raise TypeError(f"a controller policy needs a SurfaceFinishEnv (or a wrapper of one), "
                        f"got {type(inner).__name__}")
    return inner
