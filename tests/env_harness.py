"""A minimal Jacobian-based tracker for env tests (not the paper's controller): velocity along
the path tangent plus proportional position and axis correction, and a PI force loop along the
tool axis. Gains: force pole k_pad k_fp = 4000 * 2.5e-3 = 10 1/s, well inside 125 Hz."""

from __future__ import annotations

import numpy as np

from surface_finish_env.env import OBSERVATION_SLICES, SurfaceFinishEnv


class SimpleTracker:
    def __init__(self, env: SurfaceFinishEnv, move: bool = True, force_target_N: float = 10.0):
        self.env, self.move, self.force_target_N = env, move, force_target_N
        self.force_integral = 0.0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        env = self.env
        robot, path = env.robot, env.task.path
        q = obs[OBSERVATION_SLICES["joint_position_rad"]].astype(float)
        T = robot.tcp_pose(q)
        z_tool = T.rotation[:, 2]
        s_bar = float(obs[OBSERVATION_SLICES["progress"]][0]) * path.duration_s
        force = float(obs[OBSERVATION_SLICES["normal_force_N"]][0])
        error = force - self.force_target_N
        self.force_integral += error * env.dt
        v_force = -2.5e-3 * error - 1.5e-2 * self.force_integral  # along z_tool [m/s]
        linear = v_force * z_tool
        angular = np.zeros(3)
        if self.move:
            target = path.position(s_bar + 0.02)
            tangent = path.tangent(s_bar)
            correction = 5.0 * (target - path.tangent(s_bar) * 0.02 - T.translation)
            correction -= (correction @ z_tool) * z_tool  # the normal is force-controlled
            linear = linear + tangent + correction
            angular = 5.0 * np.cross(z_tool, path.tool_axis(s_bar))
        J = robot.tcp_jacobian_world(q)
        qd = np.linalg.solve(J, np.concatenate([linear, angular]))
        return (qd / robot.velocity_limits).astype(np.float32)


def reference_run_wrist_angles(env: SurfaceFinishEnv, seed: int = 0) -> tuple[list[float], dict]:
    """Run the reference policy on ``env`` to the episode's end (then close it): the last
    joint's angle [rad] after every step, and the last step's info."""
    from baselines.policies import reference_policy

    policy = reference_policy(env)
    obs, _ = env.reset(seed=seed)
    wrist, state, first = [], None, np.ones(1, dtype=bool)
    while True:
        action, state = policy.predict(obs, state=state, episode_start=first)
        first[:] = False
        obs, _, terminated, truncated, info = env.step(action)
        wrist.append(float(env.data.qpos[5]))
        if terminated or truncated:
            env.close()
            return wrist, info
