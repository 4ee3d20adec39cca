"""Env throughput against raw MuJoCo physics on the same model, in the same run."""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from surface_finish_env.env import SurfaceFinishEnv


@dataclass(frozen=True)
class ThroughputResult:
    env_steps_per_s: float
    env_step_us: float
    physics_substeps_per_env_step: int
    raw_mj_step_per_s: float
    raw_physics_per_env_step_us: float  # frame_skip raw mj_step calls [µs]

    @property
    def overhead_ratio(self) -> float:
        """Env step time / the raw physics time it contains (1 = no overhead)."""
        return self.env_step_us / self.raw_physics_per_env_step_us


def measure_throughput(
    env: SurfaceFinishEnv, action: np.ndarray, steps: int = 2000, seed: int = 0, repeats: int = 3
) -> ThroughputResult:
    """Step ``env`` with a fixed ``action`` for ``steps`` steps, then replay the same episode
    as raw ``mj_step`` calls (same model, same ctrl, same start state). Best of ``repeats``."""
    action = np.asarray(action, dtype=np.float32)
    env_times, raw_times = [], []
    for _ in range(repeats):
        env.reset(seed=seed)
        start = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset(seed=seed)
        env_times.append(time.perf_counter() - start)

        env.reset(seed=seed)
        model, data = env.model, env.data
        data.ctrl[:] = np.clip(action, -1, 1) * env.robot.velocity_limits
        n = steps * env.frame_skip
        start = time.perf_counter()
        for _ in range(n):
            mujoco.mj_step(model, data)
        raw_times.append(time.perf_counter() - start)
    env_t, raw_t = min(env_times), min(raw_times)
    return ThroughputResult(
        env_steps_per_s=steps / env_t,
        env_step_us=env_t / steps * 1e6,
        physics_substeps_per_env_step=env.frame_skip,
        raw_mj_step_per_s=steps * env.frame_skip / raw_t,
        raw_physics_per_env_step_us=raw_t / steps * 1e6,
    )
