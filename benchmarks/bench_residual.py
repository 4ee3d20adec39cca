"""Residual RL against the baselines a skeptic builds, over training seeds.

For each training seed a residual agent is trained (``baselines.training.train``), reloaded from
disk as ``surface-finish evaluate --policy residual:DIR`` does, and scored, its ``best/`` model
(selected on the periodic-evaluation seeds) and its final model, on held-out seeds that neither
training nor selection saw. Beside it, on the same held-out seeds and with the same budget:

- ``paper``: the paper's controller with the paper's force loop (``ControllerGains.paper()``);
- ``reference``: the reference policy as it ships, its force loop tuned for the robot
  (``ControllerGains.tuned``; it tares its sensor where the task starts off the part), the
  residual's base;
- ``calibrated``: the reference with a constant force-setpoint offset fitted on training seeds
  (grid ``OFFSET_GRID_N``, lowest mean force RMSE), the one-number calibration a residual
  must beat;
- ``paper_scaled``: the paper's loop with both gains (k_fp, k_fd) scaled by the factor of
  ``GAIN_SCALES`` fitted on training seeds, one-number retuning of the paper's PI;
- ``scratch``: the same algorithm commanding the joint velocities itself, no base controller.

The report is a table of mean ± std over seeds (``report.md``, ``report.json``) and a learning
curve with mean and spread over seeds and the baselines' levels (``learning_curve.png``). Exit
status 0 when the residual's mean force RMSE is ``FORCE_REDUCTION_TARGET`` below the calibrated
reference's with the path RMSE within ``PATH_INCREASE_LIMIT`` of the reference's and completion
1.0 for every seed.

    python benchmarks/bench_residual.py --seeds 0 1 2 3 4 --jobs 2          # the full run
    python benchmarks/bench_residual.py --seeds 0 --scratch-seeds 0 --timesteps 2000 \\
        --eval-episodes 2 --calibration-episodes 2 --out /tmp/dry   # dry run
"""

from __future__ import annotations

import argparse
import concurrent.futures
import multiprocessing
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

FORCE_REDUCTION_TARGET = 0.20  # relative force RMSE reduction against the calibrated reference
PATH_INCREASE_LIMIT = 0.10  # relative path RMSE increase allowed against the reference
OFFSET_GRID_N = tuple(np.round(np.arange(-1.0, 2.001, 0.25), 3))
GAIN_SCALES = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)
REPORTED = ("force_rmse_N", "force_mean_N", "path_rmse_m", "completion_rate")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    from baselines.cli.common import field_default, positive_int
    from baselines.residual import ResidualSettings
    from baselines.training import TrainingSettings

    def training(name: str):
        return field_default(TrainingSettings, name)

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--algo", default=training("algo"), help="sac | td3 | ppo")
    p.add_argument("--base", default=field_default(ResidualSettings, "base"),
                   help="base controller of the residual: reference | naive")
    p.add_argument("--scenario", default="variable")
    p.add_argument("--normal-scale", type=float,
                   default=field_default(ResidualSettings, "normal_scale_mps"),
                   help="residual velocity along the tool axis at full action [m/s] (0: off)")
    p.add_argument("--timesteps", type=positive_int, default=training("timesteps"))
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4],
                   help="training seeds of the residual (envs: seed + i)")
    p.add_argument("--scratch-seeds", type=int, nargs="*", default=None,
                   help="training seeds of the from-scratch agent (default: --seeds; none: "
                        "skip it)")
    p.add_argument("--eval-episodes", type=positive_int, default=10, help="held-out episodes")
    p.add_argument("--eval-seed", type=int, default=2_000_000,
                   help=f"first held-out seed (training: seed..; periodic evaluation: "
                        f"{training('eval_seed')}..)")
    p.add_argument("--calibration-episodes", type=positive_int, default=10,
                   help="episodes on training seeds 0.. that fit the calibrated reference "
                        "and the paper's loop's gain scale")
    p.add_argument("--eval-every", type=positive_int, default=training("eval_every_steps"))
    p.add_argument("--learning-starts", type=int, default=training("learning_starts"))
    p.add_argument("--periodic-eval-episodes", type=positive_int,
                   default=training("eval_episodes"))
    p.add_argument("--jobs", type=positive_int, default=1,
                   help="trainings run side by side in processes")
    p.add_argument("--out", default="/tmp/bench_residual", help="output folder")
    return p.parse_args(argv)


class OffsetPolicy:
    """A controller policy with its force setpoint shifted by ``offset_N`` [N]."""

    def __init__(self, policy, offset_N: float) -> None:
        self.policy, self.offset_N = policy, float(offset_N)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.policy.predict(observation, state, episode_start, deterministic,
                                   force_offset_N=self.offset_N)


def score(env, policy, episodes: int, seed: int) -> dict[str, float]:
    from baselines.training import evaluate_with_return

    return evaluate_with_return(env, policy, episodes, seed)


def fit_baselines(args: argparse.Namespace) -> dict[str, dict]:
    """The paper's loop, the reference, the calibrated reference and the paper's loop rescaled,
    fitted on training seeds 0..calibration_episodes-1, scored on the held-out seeds."""
    from baselines.policies import reference_policy
    from planners.controller import ControllerGains
    from surface_finish_env.scenarios import make_scenario_env

    env = make_scenario_env(args.scenario)
    n_fit = args.calibration_episodes

    def fit(candidates, make):
        fitted = {c: score(env, make(c), n_fit, 0) for c in candidates}
        finished = [c for c in candidates if fitted[c]["completion_rate"] == 1.0] or candidates
        best = min(finished, key=lambda c: fitted[c]["force_rmse_N"])
        return best, {str(c): fitted[c]["force_rmse_N"] for c in candidates}

    offset, offset_fit = fit(OFFSET_GRID_N, lambda c: OffsetPolicy(reference_policy(env), c))
    paper = ControllerGains.paper()

    def paper_scaled(scale):
        return reference_policy(env, replace(paper, k_fp=paper.k_fp * scale,
                                              k_fd=paper.k_fd * scale))

    scale, scale_fit = fit(GAIN_SCALES, paper_scaled)
    held_out = (args.eval_episodes, args.eval_seed)
    return {
        "paper": {"scores": score(env, reference_policy(env, paper), *held_out)},
        "reference": {"scores": score(env, reference_policy(env), *held_out)},
        "calibrated": {"offset_N": float(offset), "fit_force_rmse_N": offset_fit,
                       "scores": score(env, OffsetPolicy(reference_policy(env), offset),
                                       *held_out)},
        "paper_scaled": {"gain_scale": float(scale), "fit_force_rmse_N": scale_fit,
                         "scores": score(env, paper_scaled(scale), *held_out)},
    }


def train_residual(args: argparse.Namespace, seed: int) -> dict:
    """One residual training, scored from disk (``best/`` and final) on the held-out seeds."""
    from baselines.agent_files import load_residual_policy
    from baselines.residual import ResidualSettings
    from baselines.training import TrainingSettings, train

    settings = TrainingSettings(
        algo=args.algo, scenario=args.scenario, timesteps=args.timesteps, seed=seed,
        eval_every_steps=args.eval_every, learning_starts=args.learning_starts,
        eval_episodes=args.periodic_eval_episodes)
    residual = ResidualSettings(base=args.base, normal_scale_mps=args.normal_scale)
    out = Path(args.out) / f"residual_seed{seed}"
    t0 = time.perf_counter()
    result = train(settings, residual, out, overwrite=True)
    figures = {"seed": seed, "train_wall_time_s": time.perf_counter() - t0,
               "periodic_base": result.base_metrics,
               "timesteps": result.timesteps, "curve": [
                   (r["steps"], r["force_rmse_N"]) for r in result.evaluations],
               "residual_settings": asdict(residual)}
    for name, folder in (("best", out / "best"), ("final", out)):
        if folder.is_dir() and (folder / "model.zip").is_file():
            env, policy = load_residual_policy(folder, args.scenario)
            figures[name] = score(env, policy, args.eval_episodes, args.eval_seed)
    return figures


class _ScratchPolicy:
    """An SB3 model on the raw env: observations normalized by its training statistics."""

    def __init__(self, model, normalizer) -> None:
        self.model, self.normalizer = model, normalizer

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = self.normalizer.normalize_obs(np.asarray(observation, dtype=np.float32))
        action, _ = self.model.predict(obs, deterministic=deterministic)
        return action, state


def train_scratch(args: argparse.Namespace, seed: int) -> dict:
    """The same algorithm and budget on the env itself (no base controller), its final model
    scored on the held-out seeds."""
    import torch
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from baselines.algorithms import algorithm_class
    from baselines.training import TrainingSettings, algorithm_kwargs
    from surface_finish_env.scenarios import make_scenario_env

    settings = TrainingSettings(algo=args.algo, scenario=args.scenario,
                                timesteps=args.timesteps, seed=seed,
                                learning_starts=args.learning_starts)
    torch.set_num_threads(settings.torch_threads)
    venv = DummyVecEnv([lambda: Monitor(make_scenario_env(args.scenario))])
    venv.seed(seed)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=10.0,
                        gamma=settings.gamma)
    kwargs = algorithm_kwargs(settings)
    kwargs.pop("action_noise", None)  # sized for the residual action
    model = algorithm_class(args.algo)("MlpPolicy", venv, **kwargs)
    t0 = time.perf_counter()
    model.learn(settings.timesteps)
    wall = time.perf_counter() - t0
    venv.training = False
    env = make_scenario_env(args.scenario)
    return {"seed": seed, "train_wall_time_s": wall, "timesteps": int(model.num_timesteps),
            "final": score(env, _ScratchPolicy(model, venv), args.eval_episodes, args.eval_seed)}


def _job(kind: str, args: argparse.Namespace, seed: int) -> tuple[str, dict]:
    return kind, (train_residual if kind == "residual" else train_scratch)(args, seed)


def mean_std(runs: list[dict], key: str, metric: str) -> tuple[float, float]:
    values = [np.nan if run[key][metric] is None else run[key][metric]  # null in report.json
              for run in runs if key in run]
    return (float(np.mean(values)), float(np.std(values))) if values else (np.nan, np.nan)


def report(figures: dict) -> str:
    """The markdown table: mean ± std over seeds (one row per policy)."""
    base, runs = figures["baselines"], figures["runs"]
    lines = [f"{figures['algo'].upper()} on `{figures['scenario']}`, {figures['timesteps']} "
             f"steps per training, {figures['eval_episodes']} held-out episodes (seeds "
             f"{figures['eval_seeds'][0]}-{figures['eval_seeds'][1]}); calibrated offset "
             f"{base['calibrated']['offset_N']:+.2f} N, the paper's loop's gain scale "
             f"{base['paper_scaled']['gain_scale']:g} (fitted on training seeds)", "",
             "| policy | seeds | " + " | ".join(REPORTED) + " |",
             "|---|---|" + "---|" * len(REPORTED)]
    for name in ("paper", "paper_scaled", "reference", "calibrated"):
        m = base[name]["scores"]
        lines.append(f"| {name} | - | " + " | ".join(f"{m[k]:.4g}" for k in REPORTED) + " |")
    for kind, key in (("residual", "best"), ("residual", "final"), ("scratch", "final")):
        group = runs.get(kind, [])
        if not any(key in r for r in group):
            continue
        cells = []
        for metric in REPORTED:
            mean, std = mean_std(group, key, metric)
            cells.append(f"{mean:.4g} ± {std:.2g}")
        lines.append(f"| {kind} `{key}` | {len(group)} | " + " | ".join(cells) + " |")
    lines += ["", *(f"- {'PASS' if ok else 'FAIL'} {name}"
                    for name, ok in figures["checks"].items())]
    return "\n".join(lines)


def checks(figures: dict) -> dict[str, bool]:
    """The targets: the residual's ``best/`` against the calibrated reference (force) and the
    reference (path), completion on every seed."""
    runs = figures["runs"].get("residual", [])
    if not runs or not all("best" in r for r in runs):
        return {"residual trained": False}
    calibrated = figures["baselines"]["calibrated"]["scores"]["force_rmse_N"]
    reference = figures["baselines"]["reference"]["scores"]["force_rmse_N"]
    reference_path = figures["baselines"]["reference"]["scores"]["path_rmse_m"]
    force, _ = mean_std(runs, "best", "force_rmse_N")
    path, _ = mean_std(runs, "best", "path_rmse_m")
    return {
        f"force RMSE {100 * FORCE_REDUCTION_TARGET:.0f} % below the calibrated reference's "
        f"({force:.3f} vs {calibrated:.3f} N)":
            force <= (1.0 - FORCE_REDUCTION_TARGET) * calibrated,
        f"force RMSE {100 * FORCE_REDUCTION_TARGET:.0f} % below the tuned reference's "
        f"({force:.3f} vs {reference:.3f} N)":
            force <= (1.0 - FORCE_REDUCTION_TARGET) * reference,
        f"path RMSE within +{100 * PATH_INCREASE_LIMIT:.0f} % of the reference's":
            path <= (1.0 + PATH_INCREASE_LIMIT) * reference_path,
        "completion 1.0 on every seed": all(r["best"]["completion_rate"] == 1.0 for r in runs),
    }


def plot(figures: dict, path: Path) -> None:
    """Periodic-evaluation force RMSE over steps: mean and spread over seeds, baselines as
    horizontal lines (held-out levels)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from baselines.files import write_with

    runs = [r for r in figures["runs"].get("residual", []) if r.get("curve")]
    fig, ax = plt.subplots(figsize=(7, 4))
    if runs:
        steps = np.array([s for s, _ in runs[0]["curve"]])
        length = min(len(r["curve"]) for r in runs)
        values = np.array([[v for _, v in r["curve"][:length]] for r in runs])
        mean, std = values.mean(axis=0), values.std(axis=0)
        ax.plot(steps[:length], mean, "o-", label=f"residual (mean of {len(runs)} seeds)")
        ax.fill_between(steps[:length], mean - std, mean + std, alpha=0.25, label="± std")
        periodic = runs[0].get("periodic_base", {}).get("reference")
        if periodic:  # the curve's own seeds: the level it is to be compared with
            ax.axhline(periodic["force_rmse_N"], color="tab:blue", linestyle="--",
                       label="reference on the periodic-evaluation seeds")
    for (name, entry), style in zip(figures["baselines"].items(),
                                    ("--", "-.", ":", (0, (5, 1))), strict=True):
        ax.axhline(entry["scores"]["force_rmse_N"], color="k", linestyle=style,
                   label=f"{name} (held-out seeds)")
    scratch = figures["runs"].get("scratch", [])
    if scratch:
        level, _ = mean_std(scratch, "final", "force_rmse_N")
        if np.isfinite(level):
            ax.axhline(level, color="tab:red", linestyle=":", label="scratch (final)")
    ax.set_xlabel("env steps")
    ax.set_ylabel("force RMSE [N]")
    ax.set_title(f"{figures['algo'].upper()} residual on {figures['scenario']}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    write_with(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    from baselines.files import check_output_dir, json_safe, write_json, write_text

    args = parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    check_output_dir(out)
    scratch_seeds = args.seeds if args.scratch_seeds is None else args.scratch_seeds
    t0 = time.perf_counter()
    baselines = fit_baselines(args)
    print(f"baselines fitted in {time.perf_counter() - t0:.0f} s", flush=True)
    jobs = [("residual", s) for s in args.seeds] + [("scratch", s) for s in scratch_seeds]
    runs: dict[str, list[dict]] = {"residual": [], "scratch": []}
    context = multiprocessing.get_context("spawn")  # no forked MuJoCo or torch state
    with concurrent.futures.ProcessPoolExecutor(args.jobs, mp_context=context) as pool:
        futures = [pool.submit(_job, kind, args, seed) for kind, seed in jobs]
        for future in concurrent.futures.as_completed(futures):
            kind, run = future.result()
            runs[kind].append(run)
            print(f"{kind} seed {run['seed']}: {run['train_wall_time_s'] / 60:.1f} min", flush=True)
    for group in runs.values():
        group.sort(key=lambda r: r["seed"])
    figures = {"algo": args.algo, "scenario": args.scenario, "timesteps": args.timesteps,
               "eval_episodes": args.eval_episodes,
               "eval_seeds": [args.eval_seed, args.eval_seed + args.eval_episodes - 1],
               "calibration_seeds": [0, args.calibration_episodes - 1],
               "baselines": baselines, "runs": runs, "wall_time_s": time.perf_counter() - t0}
    figures["checks"] = checks(figures)
    text = report(figures)
    write_json(out / "report.json", json_safe(figures))
    write_text(out / "report.md", text + "\n")
    plot(figures, out / "learning_curve.png")
    print(text)
    return 0 if all(figures["checks"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
