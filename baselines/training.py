"""Train a residual agent with stable-baselines3: vec envs, monitor, evaluation, checkpoints.

``train(TrainingSettings(...), ResidualSettings(...), out_dir)`` writes into ``out_dir``:

- ``model.zip``, ``vecnormalize.pkl`` (observation statistics, if normalized) and
  ``residual.json`` (algo, scenario, env options, residual settings): what
  ``baselines.agent_files.load_residual_policy`` reloads;
- ``monitor.csv``: one row per training episode with its return, length and the episode sums
  of the reward terms (``return_<term>``) and ``is_success``;
- ``eval_log.csv`` / ``eval_log.json``: periodic deterministic evaluations on held-out seeds
  (``eval_seed``, ``eval_seed + 1``, ...; training envs are seeded ``seed + i``) with the
  project's metrics (force RMSE, path RMSE, completion) and the return, plus the base
  controller's (and the reference's) level on the same seeds;
- ``learning_curve.png``: evaluation force RMSE and return against env steps, with the
  base controller alone as horizontal lines;
- ``best/``: a loadable agent directory (same files) of the evaluation with the lowest force
  RMSE among those that completed every episode (model selection on the periodic-evaluation
  seeds, disjoint from the training seeds: benchmark on other seeds still);
- ``checkpoints/``: the model (and normalization) every ``checkpoint_every_steps``;
- ``tensorboard/`` if asked (needs the ``tensorboard`` package).

torch and SB3 are imported inside the functions: importing this module needs neither.
"""

from __future__ import annotations

import csv
import functools
import importlib.util
import io
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from baselines.agent_files import ResidualConfig, save_residual
from baselines.algorithms import ALGORITHMS, algorithm_class
from baselines.evaluation import evaluate_episodes
from baselines.files import claim_output_dir, write_json, write_text, write_with
from baselines.residual import (
    RESIDUAL_ACTION_SIZE,
    RESIDUAL_REWARD_TERMS,
    ResidualPolicy,
    ResidualSettings,
    make_base_policy,
    make_residual_env,
)
from surface_finish_env.scenarios import make_scenario_env, scenario_options

EVAL_METRICS = ("force_rmse_N", "force_mean_N", "path_rmse_m", "completion_rate")
MONITOR_KEYWORDS = (*(f"return_{t}" for t in RESIDUAL_REWARD_TERMS), "is_success")


@dataclass(frozen=True)
class TrainingSettings:
    """How to train. Off-policy options (buffer, train_freq, ...) apply to SAC and TD3,
    ``n_steps`` / ``n_epochs`` to PPO. Steps count env steps over all envs."""

    algo: str = field(default="sac", metadata={"doc": "algorithm: sac | td3 | ppo"})
    scenario: str = field(default="randomized", metadata={"doc": "training scenario"})
    timesteps: int = field(default=200_000, metadata={"doc": "env steps, over all envs"})
    n_envs: int = field(default=1, metadata={"doc": "parallel envs (> 1: subprocesses)"})
    seed: int = field(default=0, metadata={"doc": "model and training envs (env i: seed + i)"})
    robot: str = field(default="ur10", metadata={"doc": "robot"})
    workpiece: str | None = field(default=None, metadata={
        "doc": "part: a built-in name or a part file at the robot's default placement "
               "(None: the env's default, the blade)"})
    net_arch: tuple[int, ...] = (128, 128)
    learning_rate: float = 3e-4
    # horizon ~ 100 steps = 0.8 s at 125 Hz: a few force-offset time constants
    gamma: float = field(default=0.99, metadata={"doc": "discount factor"})
    batch_size: int = 256
    buffer_size: int = 200_000
    learning_starts: int = field(default=5_000, metadata={
        "doc": "off-policy: random steps before learning"})
    train_freq: int = 8  # env steps (per env) between updates
    gradient_steps: int = 4  # updates per train_freq: 0.5 per env step, sized for 2 CPU cores
    n_steps: int = 1024  # PPO rollout length per env
    n_epochs: int = 10  # PPO epochs per rollout
    normalize_observations: bool = True  # VecNormalize on observations (not rewards)
    eval_every_steps: int = field(default=10_000, metadata={
        "doc": "env steps between periodic evaluations"})
    eval_episodes: int = field(default=10, metadata={
        "doc": "episodes per periodic evaluation (best/ is chosen on them)"})
    eval_seed: int = 1_000_000  # held-out: disjoint from the training envs' seeds
    checkpoint_every_steps: int = field(default=50_000, metadata={
        "doc": "env steps between checkpoints"})
    tensorboard: bool = False
    progress_bar: bool = False
    torch_threads: int = 1  # small MLPs: one thread is as fast and leaves the other core
    verbose: int = 0

    def __post_init__(self) -> None:
        if self.algo not in ALGORITHMS:
            raise ValueError(f"unknown algo {self.algo!r}; valid algos: {list(ALGORITHMS)}")
        scenario_options(self.scenario)  # raises with the valid names
        for name in ("timesteps", "n_envs", "batch_size", "buffer_size", "train_freq",
                     "gradient_steps", "n_steps", "n_epochs", "eval_every_steps",
                     "eval_episodes", "checkpoint_every_steps", "torch_threads"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.learning_starts < 0:
            raise ValueError(f"learning_starts must be >= 0, got {self.learning_starts}")
        if self.workpiece is not None and not (isinstance(self.workpiece, str)
                                               and self.workpiece):
            raise ValueError(f"workpiece must be a part name or file, got {self.workpiece!r}")
        if not all(int(n) >= 1 for n in self.net_arch):
            raise ValueError(f"net_arch must be positive layer sizes, got {self.net_arch}")
        if not (0.0 < self.gamma <= 1.0 and self.learning_rate > 0.0):
            raise ValueError(f"need 0 < gamma <= 1 and learning_rate > 0, got gamma "
                             f"{self.gamma}, learning_rate {self.learning_rate}")

    @property
    def env_options(self) -> dict[str, str]:
        """The env keywords of every env of a run (training, evaluation, the saved agent's)."""
        options = {"robot": self.robot}
        if self.workpiece is not None:
            options["workpiece"] = self.workpiece
        return options


@dataclass(frozen=True)
class TrainingResult:
    """What ``train`` produced."""

    out_dir: Path
    timesteps: int  # env steps trained
    wall_time_s: float  # learn() time, evaluations and checkpoints included
    evaluations: tuple[dict[str, float], ...]  # eval_log rows
    base_metrics: dict[str, dict[str, float]]  # base controller(s) alone on the eval seeds
    model: Any  # the trained SB3 model
    normalizer: Any  # its VecNormalize (observation statistics), or None


RUN_FILES = ("model.zip", "vecnormalize.pkl", "residual.json", "eval_log.csv", "eval_log.json",
             "monitor.csv", "learning_curve.png", "checkpoints", "best", "tensorboard")
"""What ``train`` writes into its output folder."""


def prepare_output_dir(out_dir: str | Path, overwrite: bool = False) -> Path:
    """The output folder, made if needed. A folder holding a run (any of ``RUN_FILES``) is
    refused unless ``overwrite``, which removes that run's files first: a new run never mixes
    with an old run's checkpoints. ``OutputPathError`` otherwise."""
    return claim_output_dir(out_dir, RUN_FILES, "a training run", overwrite)


def check_tensorboard() -> None:
    """``ValueError`` unless the ``tensorboard`` package is importable."""
    if importlib.util.find_spec("tensorboard") is None:
        raise ValueError("tensorboard logging needs the tensorboard package "
                         "(pip install tensorboard), which is not installed")


def algorithm_kwargs(settings: TrainingSettings) -> dict[str, Any]:
    """SB3 constructor keyword arguments of ``settings.algo`` (besides policy and env)."""
    s = settings
    common = {"learning_rate": s.learning_rate, "gamma": s.gamma, "seed": s.seed,
              "verbose": s.verbose, "device": "cpu",
              "policy_kwargs": {"net_arch": list(s.net_arch)}}
    if s.algo == "ppo":
        batch = min(s.batch_size, s.n_steps * s.n_envs)
        return {**common, "n_steps": s.n_steps, "n_epochs": s.n_epochs, "batch_size": batch}
    off_policy = {"batch_size": s.batch_size, "buffer_size": s.buffer_size,
                  "learning_starts": s.learning_starts, "train_freq": s.train_freq,
                  "gradient_steps": s.gradient_steps}
    if s.algo == "td3":
        from stable_baselines3.common.noise import NormalActionNoise

        noise = NormalActionNoise(np.zeros(RESIDUAL_ACTION_SIZE),
                                  0.1 * np.ones(RESIDUAL_ACTION_SIZE))
        return {**common, **off_policy, "action_noise": noise}
    return {**common, **off_policy}


def make_training_env(settings: TrainingSettings, residual: ResidualSettings,
                      monitor_file: Path | None = None):
    """The vectorized training env: n_envs ``ResidualEnv`` (subprocesses when > 1), monitored,
    observation-normalized if asked."""
    from stable_baselines3.common.vec_env import (
        DummyVecEnv,
        SubprocVecEnv,
        VecMonitor,
        VecNormalize,
    )

    factory = functools.partial(make_residual_env, settings.scenario, residual,
                                **settings.env_options)
    fns = [factory] * settings.n_envs
    venv = SubprocVecEnv(fns) if settings.n_envs > 1 else DummyVecEnv(fns)
    venv.seed(settings.seed)
    venv = VecMonitor(venv, None if monitor_file is None else str(monitor_file),
                      info_keywords=MONITOR_KEYWORDS)
    if settings.normalize_observations:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=10.0,
                            gamma=settings.gamma)
    return venv


class _ReturnRecorder:
    """Forwards to a ``SurfaceFinishEnv`` and sums the rewards of each episode."""

    def __init__(self, env: Any) -> None:
        self.env = env
        self.returns: list[float] = []

    def reset(self, **kwargs: Any):
        self.returns.append(0.0)
        return self.env.reset(**kwargs)

    def step(self, action: np.ndarray):
        out = self.env.step(action)
        self.returns[-1] += float(out[1])
        return out

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)


def evaluate_with_return(env: Any, policy: Any, episodes: int, seed: int) -> dict[str, float]:
    """``baselines.evaluation.evaluate_episodes`` metrics of ``policy`` on ``env`` (seeds
    ``seed``...) plus ``return_mean`` / ``return_std`` (env reward summed per episode)."""
    recorder = _ReturnRecorder(env)
    result = evaluate_episodes(recorder, policy, episodes, seed)
    metrics = {k: float(result.metrics[k]) for k in EVAL_METRICS}
    metrics["return_mean"] = float(np.mean(recorder.returns))
    metrics["return_std"] = float(np.std(recorder.returns))
    return metrics


def _eval_callback_class():
    from stable_baselines3.common.callbacks import BaseCallback

    class ResidualEvalCallback(BaseCallback):
        """Every ``every`` env steps (and at the end), evaluate the agent deterministically
        through ``ResidualPolicy`` on the held-out seeds; log rows to ``writer``."""

        def __init__(self, env: Any, residual: ResidualSettings, settings: TrainingSettings,
                     writer: _EvalLog, normalizer: Any, best_dir: Path,
                     config: ResidualConfig) -> None:
            super().__init__()
            self._best_dir, self._config = best_dir, config
            self._best_force_rmse = float("inf")
            self._env, self._residual, self._settings = env, residual, settings
            self._writer, self._normalizer = writer, normalizer
            self._done_evals = 0
            self._last_step = -1
            self._t0 = time.perf_counter()

        def _on_step(self) -> bool:
            if self.num_timesteps // self._settings.eval_every_steps > self._done_evals:
                self._done_evals = self.num_timesteps // self._settings.eval_every_steps
                self._evaluate()
            return True

        def _on_training_end(self) -> None:
            if self._last_step != self.num_timesteps:
                self._evaluate()

        def _evaluate(self) -> None:
            s = self._settings
            policy = ResidualPolicy(self._env, self.model, self._residual, self._normalizer)
            metrics = evaluate_with_return(self._env, policy, s.eval_episodes, s.eval_seed)
            best = (metrics["completion_rate"] == 1.0
                    and metrics["force_rmse_N"] < self._best_force_rmse)
            if best:
                self._best_force_rmse = metrics["force_rmse_N"]
                save_residual(self._best_dir, self.model, self._config, self._normalizer)
            row = {"steps": int(self.num_timesteps),
                   "wall_time_s": time.perf_counter() - self._t0, **metrics, "best": int(best)}
            self._writer.append(row)
            self._last_step = self.num_timesteps
            for key, value in metrics.items():
                self.logger.record(f"eval/{key}", value)

    return ResidualEvalCallback


class _EvalLog:
    """Evaluation rows, rewritten to CSV and JSON after each evaluation."""

    def __init__(self, out_dir: Path, base_metrics: dict[str, dict[str, float]],
                 meta: dict[str, Any]) -> None:
        self.out_dir = out_dir
        self.base_metrics = base_metrics
        self.meta = meta
        self.rows: list[dict[str, float]] = []

    def append(self, row: dict[str, float]) -> None:
        self.rows.append(row)
        self.write()

    def write(self) -> None:
        if not self.rows:
            return
        table = io.StringIO()
        writer = csv.DictWriter(table, fieldnames=list(self.rows[0]))
        writer.writeheader()
        writer.writerows(self.rows)
        write_text(self.out_dir / "eval_log.csv", table.getvalue())
        write_json(self.out_dir / "eval_log.json",
                   {**self.meta, "base": self.base_metrics, "evaluations": self.rows})


def base_levels(settings: TrainingSettings, residual: ResidualSettings, episodes: int,
                seed: int) -> dict[str, dict[str, float]]:
    """The base controller alone (and the reference, if the base is another) on the seeds."""
    env = make_scenario_env(settings.scenario, **settings.env_options)
    names = dict.fromkeys([residual.base, "reference"])
    return {name: evaluate_with_return(env, make_base_policy(env, name), episodes, seed)
            for name in names}


def train(settings: TrainingSettings, residual: ResidualSettings = ResidualSettings(),  # noqa: B008
          out_dir: str | Path = "residual_agent", overwrite: bool = False) -> TrainingResult:
    """Train a residual agent and save everything ``load_residual_policy`` needs (module
    docstring) into ``out_dir`` (``prepare_output_dir``: an earlier run there is refused
    unless ``overwrite``)."""
    import torch
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback

    if settings.tensorboard:
        check_tensorboard()
    if settings.progress_bar:
        for package in ("tqdm", "rich"):
            if importlib.util.find_spec(package) is None:
                raise ValueError(f"progress_bar needs the {package} package, not installed")
    out = prepare_output_dir(out_dir, overwrite)
    torch.set_num_threads(settings.torch_threads)

    base = base_levels(settings, residual, settings.eval_episodes, settings.eval_seed)
    meta = {"training": {**asdict(settings), "net_arch": list(settings.net_arch)},
            "residual": asdict(residual)}
    writer = _EvalLog(out, base, meta)
    venv = make_training_env(settings, residual, out / "monitor.csv")
    normalizer = venv if settings.normalize_observations else None
    eval_env = make_scenario_env(settings.scenario, **settings.env_options)
    config = ResidualConfig(settings.algo, settings.scenario, residual,
                            settings.env_options, settings.normalize_observations)
    callbacks = [
        _eval_callback_class()(eval_env, residual, settings, writer, normalizer, out / "best",
                               config),
        CheckpointCallback(max(settings.checkpoint_every_steps // settings.n_envs, 1),
                           str(out / "checkpoints"), name_prefix="model",
                           save_vecnormalize=settings.normalize_observations),
    ]
    model = algorithm_class(settings.algo)(
        "MlpPolicy", venv, **algorithm_kwargs(settings),
        tensorboard_log=str(out / "tensorboard") if settings.tensorboard else None)
    t0 = time.perf_counter()
    try:
        model.learn(settings.timesteps, callback=CallbackList(callbacks),
                    progress_bar=settings.progress_bar)
    finally:
        venv.close()
    wall = time.perf_counter() - t0
    save_residual(out, model, config, normalizer)
    writer.meta = {**meta, "training_wall_time_s": wall, "timesteps": int(model.num_timesteps)}
    writer.write()
    plot_learning_curve(writer.rows, base, out / "learning_curve.png",
                        title=f"{settings.algo.upper()} residual on {residual.base}, "
                              f"{settings.scenario}")
    return TrainingResult(out, int(model.num_timesteps), wall, tuple(writer.rows), base, model,
                          normalizer)


def plot_learning_curve(rows: list[dict[str, float]], base: dict[str, dict[str, float]],
                        path: Path, title: str = "") -> Path:
    """Evaluation force RMSE [N] and return against env steps, base levels as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["steps"] for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, key, label in ((axes[0], "force_rmse_N", "eval force RMSE [N]"),
                           (axes[1], "return_mean", "eval return (env reward, unshaped)")):
        ax.plot(steps, [r[key] for r in rows], "o-", label="residual agent")
        for (name, metrics), style in zip(base.items(), ("--", ":"), strict=False):
            ax.axhline(metrics[key], color="k", linestyle=style, label=f"{name} alone")
        ax.set_xlabel("env steps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(title)
    fig.tight_layout()
    write_with(path, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)
    return path
