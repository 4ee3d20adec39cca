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


# --- Parallel evaluation: the same episodes spread over local processes --------------------

WORKER_START_METHODS = ("spawn", "forkserver")
"""Process start methods ``evaluate_episodes_parallel`` accepts: a forked child would inherit
the parent's MuJoCo/OpenGL (EGL) state, so workers are started fresh."""

FORKSERVER_PRELOAD = ("baselines.policy_loading", "baselines.evaluation")
"""Modules the fork server imports before it forks the workers (no OpenGL context is made
by importing them: the server has none to share)."""

_WORKER: dict[str, Any] = {}  # in a worker process: its own (env, policy), built once


def _init_worker(factory: Any) -> None:
    env, policy = factory()
    _WORKER["env"], _WORKER["policy"] = env, policy


def _worker_episode(seed: int) -> tuple[int, EvaluationResult]:
    """One episode on seed ``seed`` with the worker's env and policy."""
    return seed, evaluate_episodes(_WORKER["env"], _WORKER["policy"], 1, seed)


def merge_results(results: list[EvaluationResult]) -> EvaluationResult:
    """One ``EvaluationResult`` from one-episode results, in the given order (seed order):
    the averaged metrics are computed as ``evaluate_episodes`` does, so they are the serial
    run's bit for bit; ``steps_per_s`` is total steps over the summed episode times."""
    per_episode = [m for r in results for m in r.per_episode]
    logs = [log for r in results for log in r.logs]
    tips = [tip for r in results for tip in r.tip_paths_world]
    frames = results[0].frames if results else []
    steps, seconds = 0, 0.0
    for r in results:  # one env step per log entry; time back from each result's rate
        n = sum(len(log.time_s) for log in r.logs)
        steps, seconds = steps + n, seconds + n / r.metrics["steps_per_s"]
    numeric = [{k: v for k, v in m.items() if k != "termination_reason"} for m in per_episode]
    averaged = average_metrics(numeric)
    averaged["steps_per_s"] = steps / seconds
    return EvaluationResult(averaged, per_episode, logs, tips, frames)


def evaluate_episodes_parallel(
    factory: Any,
    episodes: int = 1,
    seed: int = 0,
    workers: int = 2,
    progress: bool = False,
    first_episode: tuple[SurfaceFinishEnv, Policy] | None = None,
    record_frames_every: int = 0,
    start_method: str | None = None,
) -> EvaluationResult:
    """``evaluate_episodes`` with the episodes spread over ``workers`` local processes.

    ``factory()`` -> (env, policy) is called once in each worker (it must be picklable: e.g.
    ``functools.partial(baselines.policy_loading.load_policy, spec, scenario, robot=...)``),
    so each worker has its own env and policy; episode i runs on seed ``seed + i`` and the
    results are merged in seed order, so the metrics are those of the serial run on the same
    seeds (``steps_per_s`` aside, a timing). ``first_episode``: an (env, policy) of the
    calling process that runs episode 0 here instead, while the workers run the others (for
    frames: ``record_frames_every`` applies to it, as in ``evaluate_episodes``). Workers are
    started with ``start_method`` (``spawn`` or ``forkserver``: never forked, see
    ``WORKER_START_METHODS``; None: ``forkserver`` where the platform has it, which imports
    the project once for all workers, else ``spawn``). A failure in a worker is raised here.
    """
    import multiprocessing
    from concurrent.futures import as_completed

    from tqdm.auto import tqdm

    from planners.worker_pool import process_pool

    if int(workers) < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if int(episodes) < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if start_method is None:
        start_method = ("forkserver" if "forkserver" in multiprocessing.get_all_start_methods()
                        else "spawn")
    if start_method not in WORKER_START_METHODS:
        raise ValueError(f"start_method must be one of {WORKER_START_METHODS} (a forked worker "
                         f"would share the parent's MuJoCo/EGL state), got {start_method!r}")
    seeds = list(range(seed, seed + episodes))
    by_seed: dict[int, EvaluationResult] = {}
    remote = seeds[1:] if first_episode is not None else seeds
    bar = tqdm(total=episodes, desc="episodes", disable=not progress)
    if remote:
        # the fork server imports the project once for all workers; Ctrl-C ends the workers
        with process_pool(min(int(workers), len(remote)), start_method,
                          initializer=_init_worker, initargs=(factory,),
                          preload=FORKSERVER_PRELOAD) as pool:
            futures = [pool.submit(_worker_episode, s) for s in remote]
            if first_episode is not None:
                env, policy = first_episode
                by_seed[seed] = evaluate_episodes(env, policy, 1, seed,
                                                  record_frames_every=record_frames_every)
                bar.update(1)
            for future in as_completed(futures):
                done_seed, result = future.result()
                by_seed[done_seed] = result
                bar.update(1)
    else:  # one episode, run here
        env, policy = first_episode
        by_seed[seed] = evaluate_episodes(env, policy, 1, seed,
                                          record_frames_every=record_frames_every)
        bar.update(1)
    bar.close()
    return merge_results([by_seed[s] for s in seeds])


class _EpisodeWorker:
    """A Ray actor's state for ``evaluate_episodes_ray``: its own env and policy."""

    def __init__(self, factory: Any) -> None:
        self.env, self.policy = factory()

    def episode(self, seed: int):
        return evaluate_episodes(self.env, self.policy, 1, seed)


def evaluate_episodes_ray(factory: Any, episodes: int = 1, seed: int = 0, workers: int = 2,
                          address: str | None = None, first_episode: Any = None,
                          record_frames_every: int = 0, cpus_per_worker: float = 1.0):
    """``evaluate_episodes_parallel`` with Ray actors as the workers, on a
    local Ray (``address`` None: started and stopped here) or a cluster (``check_address``):
    ``workers`` actors each build their env and policy with ``factory()`` (picklable), episode
    i runs on seed ``seed + i``, and the results are merged in seed order (the serial run's
    metrics). ``first_episode``: an (env, policy) of this process for episode 0 (frames)."""
    from baselines.ray_cluster import check_address, check_ray, connect_ray

    if int(workers) < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if int(episodes) < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    check_ray()
    check_address(address)
    seeds = list(range(seed, seed + episodes))
    remote_seeds = seeds[1:] if first_episode is not None else seeds
    import ray
    from ray.util import ActorPool

    connect_ray(address)
    try:
        results = []
        if remote_seeds:
            actor = ray.remote(num_cpus=cpus_per_worker)(_EpisodeWorker)
            pool = ActorPool([actor.remote(factory)
                              for _ in range(min(int(workers), len(remote_seeds)))])
            pending = pool.map(lambda a, s: a.episode.remote(s), remote_seeds)  # in order
            if first_episode is not None:
                env, policy = first_episode
                results.append(evaluate_episodes(env, policy, 1, seed,
                                                 record_frames_every=record_frames_every))
            results.extend(pending)
        else:
            env, policy = first_episode
            results.append(evaluate_episodes(env, policy, 1, seed,
                                             record_frames_every=record_frames_every))
    finally:
        ray.shutdown()
    return merge_results(results)
