"""Score any policy with SB3's ``predict`` protocol on the finishing task."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from baselines.metrics import EpisodeLog, average_metrics, episode_metrics
from surface_finish_env.env import SurfaceFinishEnv


class Policy(Protocol):
    def predict(self, observation: np.ndarray, state: Any = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]: ...


@dataclass
class EvaluationResult:
    metrics: dict[str, float]  # averaged over episodes, flat keys
    per_episode: list[dict[str, float]]
    logs: list[EpisodeLog]
    tip_paths_world: list[np.ndarray] = field(default_factory=list)  # (T, 3) per episode
    frames: list[np.ndarray] = field(default_factory=list)  # of the first episode, if asked


def evaluate_episodes(
    env: SurfaceFinishEnv,
    policy: Policy,
    episodes: int = 1,
    seed: int = 0,
    progress: bool = False,
    record_frames_every: int = 0,
) -> EvaluationResult:
    """Run ``episodes`` episodes (seeds ``seed``, ``seed + 1``, ...) and compute the metrics.

    ``steps_per_s`` in the result counts env steps with the policy in the loop.
    ``record_frames_every`` > 0 renders every n-th step of the first episode (the env must
    have ``render_mode="rgb_array"``).
    """
    from tqdm.auto import tqdm

    per_episode, logs, tips, frames = [], [], [], []
    total_steps, total_time = 0, 0.0
    for episode in tqdm(range(episodes), desc="episodes", disable=not progress):
        obs, info = env.reset(seed=seed + episode)
        log = EpisodeLog(env.dt, env.task.path.speed_mps, env.task.path.length_m,
                         env.force_target_N)
        tip = [info["pad_tip_world_m"]]
        state, start = None, np.ones(1, dtype=bool)
        t0 = time.perf_counter()
        while True:
            action, state = policy.predict(obs, state=state, episode_start=start,
                                           deterministic=True)
            start = np.zeros(1, dtype=bool)
            obs, _, terminated, truncated, info = env.step(action)
            log.record(info)
            tip.append(info["pad_tip_world_m"])
            total_steps += 1
            if record_frames_every and episode == 0 and total_steps % record_frames_every == 0:
                frames.append(env.render())
            if terminated or truncated:
                break
        total_time += time.perf_counter() - t0
        metrics = episode_metrics(log)
        metrics["termination_reason"] = info["termination_reason"]
        per_episode.append(metrics)
        logs.append(log)
        tips.append(np.array(tip))
    numeric = [{k: v for k, v in m.items() if k != "termination_reason"} for m in per_episode]
    averaged = average_metrics(numeric)
    averaged["steps_per_s"] = total_steps / total_time
    return EvaluationResult(averaged, per_episode, logs, tips, frames)
