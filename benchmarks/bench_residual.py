"""Target benchmark of issue 5: a residual agent against its base controller alone.

Trains a residual agent (``baselines.training.train``) on a scenario, reloads it from disk
(``load_residual_policy``, as ``surface-finish evaluate --policy residual:DIR`` does) and
scores it, the reference controller alone and the base alone (if another) on held-out seeds.

Targets (``randomized``, SAC on the reference): force RMSE at least 30 % below the reference
alone, path RMSE at most 10 % above it, completion 1.0, within 200k env steps and 30 min.

    python benchmarks/bench_residual.py                      # the full run, ~20 min per base
    python benchmarks/bench_residual.py --base reference naive
    python benchmarks/bench_residual.py --timesteps 2000 --eval-episodes 2   # dry run
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

FORCE_REDUCTION_TARGET = 0.30  # relative force RMSE reduction against the reference alone
PATH_INCREASE_LIMIT = 0.10  # relative path RMSE increase allowed
MAX_STEPS = 200_000
MAX_WALL_S = 30 * 60.0
REPORTED = ("force_rmse_N", "force_mean_N", "path_rmse_m", "completion_rate", "return_mean")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    from baselines.cli.common import field_default
    from baselines.residual import ResidualSettings
    from baselines.training import TrainingSettings

    def residual(name: str):
        return field_default(ResidualSettings, name)

    def training(name: str):
        return field_default(TrainingSettings, name)

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algo", default=training("algo"), help="sac | td3 | ppo")
    p.add_argument("--base", nargs="+", default=["reference"],
                   help="base controller(s), trained one after the other: reference naive")
    p.add_argument("--scenario", default=training("scenario"))
    p.add_argument("--timesteps", type=int, default=MAX_STEPS)
    p.add_argument("--seed", type=int, default=training("seed"),
                   help="training seed (envs: seed + i)")
    p.add_argument("--eval-episodes", type=int, default=10, help="held-out episodes")
    p.add_argument("--eval-seed", type=int, default=2_000_000,
                   help=f"first held-out seed (training: seed..; periodic evals: "
                        f"{training('eval_seed')}..)")
    p.add_argument("--eval-every", type=int, default=training("eval_every_steps"))
    p.add_argument("--learning-starts", type=int, default=training("learning_starts"))
    p.add_argument("--force-reward-scale", type=float, default=residual("force_reward_scale"),
                   help="shaping: the env's force reward term times this (1: env reward)")
    p.add_argument("--linear-scale", type=float, default=residual("linear_scale_mps"),
                   help="[m/s] at full residual (0: force-only residual; e.g. 0.005)")
    p.add_argument("--angular-scale", type=float, default=residual("angular_scale_rad_s"),
                   help="[rad/s] at full residual (0: none; e.g. 0.05)")
    p.add_argument("--force-offset-time-constant", type=float,
                   default=residual("force_offset_time_constant_s"),
                   help="[s] low-pass of the force offset towards the agent's target")
    p.add_argument("--gamma", type=float, default=training("gamma"), help="discount factor")
    p.add_argument("--periodic-eval-episodes", type=int, default=training("eval_episodes"))
    p.add_argument("--select", choices=["best", "final"], default="best",
                   help="score DIR/best (lowest periodic-eval force RMSE) or the final model")
    p.add_argument("--out", default="/tmp/bench_residual", help="one sub-directory per base")
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


def run_base(args: argparse.Namespace, base: str) -> dict:
    """Train on ``base``, reload and score it; returns the figures."""
    from baselines.agent_files import load_residual_policy
    from baselines.residual import ResidualSettings, make_base_policy
    from baselines.training import TrainingSettings, evaluate_with_return, train
    from surface_finish_env.scenarios import make_scenario_env

    settings = TrainingSettings(
        algo=args.algo, scenario=args.scenario, timesteps=args.timesteps, seed=args.seed,
        eval_every_steps=args.eval_every, learning_starts=args.learning_starts,
        eval_episodes=args.periodic_eval_episodes, gamma=args.gamma,
        progress_bar=not args.no_progress)
    residual = ResidualSettings(base=base, force_reward_scale=args.force_reward_scale,
                                linear_scale_mps=args.linear_scale,
                                force_offset_time_constant_s=args.force_offset_time_constant,
                                angular_scale_rad_s=args.angular_scale)
    out = Path(args.out) / f"{args.algo}_{base}"
    t0 = time.perf_counter()
    result = train(settings, residual, out)
    total_train_s = time.perf_counter() - t0

    agent_dir = out / "best" if args.select == "best" and (out / "best").is_dir() else out
    env, policy = load_residual_policy(agent_dir, args.scenario)
    scores = {"residual": evaluate_with_return(env, policy, args.eval_episodes, args.eval_seed)}
    plain = make_scenario_env(args.scenario, robot=settings.robot)
    for name in dict.fromkeys(["reference", base]):
        scores[name] = evaluate_with_return(plain, make_base_policy(plain, name),
                                            args.eval_episodes, args.eval_seed)
    figures = {
        "base": base, "algo": args.algo, "scenario": args.scenario,
        "timesteps": result.timesteps, "learn_wall_time_s": result.wall_time_s,
        "train_wall_time_s": total_train_s, "eval_episodes": args.eval_episodes,
        "eval_seeds": [args.eval_seed, args.eval_seed + args.eval_episodes - 1],
        "path_speed_mps": float(env.task.path.speed_mps), "agent_dir": str(agent_dir),
        "residual_settings": asdict(residual), "scores": scores,
    }
    figures["checks"] = checks(figures)
    (out / "benchmark.json").write_text(json.dumps(figures, indent=2) + "\n")
    return figures


def checks(figures: dict) -> dict[str, bool]:
    """The targets, against the reference alone."""
    agent, ref = figures["scores"]["residual"], figures["scores"]["reference"]
    return {
        "force_rmse_reduced_30pct": agent["force_rmse_N"]
        <= (1.0 - FORCE_REDUCTION_TARGET) * ref["force_rmse_N"],
        "path_rmse_within_10pct": agent["path_rmse_m"]
        <= (1.0 + PATH_INCREASE_LIMIT) * ref["path_rmse_m"],
        "completion_1": agent["completion_rate"] == 1.0,
        "steps_within_200k": figures["timesteps"] <= MAX_STEPS,
        "wall_within_30min": figures["train_wall_time_s"] <= MAX_WALL_S,
    }


def report(figures: dict) -> str:
    ref = figures["scores"]["reference"]
    lines = [f"{figures['algo'].upper()} residual on {figures['base']}, {figures['scenario']} "
             f"(v_d {figures['path_speed_mps']:.3f} m/s): {figures['timesteps']} steps, "
             f"training {figures['train_wall_time_s'] / 60:.1f} min, "
             f"{figures['eval_episodes']} held-out episodes (seeds {figures['eval_seeds']}), "
             f"agent {figures['agent_dir']}",
             f"  {'policy':14s}" + "".join(f"{k:>17s}" for k in REPORTED)]
    for name, m in figures["scores"].items():
        lines.append(f"  {name:14s}" + "".join(f"{m[k]:17.5g}" for k in REPORTED))
    agent = figures["scores"]["residual"]
    lines.append(f"  force RMSE {100 * (agent['force_rmse_N'] / ref['force_rmse_N'] - 1):+.1f} %, "
                 f"path RMSE {100 * (agent['path_rmse_m'] / ref['path_rmse_m'] - 1):+.1f} % "
                 "against the reference alone")
    lines += [f"  {'PASS' if ok else 'FAIL'}  {name}" for name, ok in figures["checks"].items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    all_ok = True
    for base in args.base:
        figures = run_base(args, base)
        print(report(figures), flush=True)
        all_ok &= all(figures["checks"].values()) or base != "reference"
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
