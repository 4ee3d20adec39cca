"""``surface-finish train``: a residual RL agent (SB3) on top of the reference controller."""

from __future__ import annotations

import argparse
import sys


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "train", help="train a residual RL agent on top of a model-based controller")
    p.add_argument("--algo", default="sac", help="sac | td3 | ppo (default sac)")
    p.add_argument("--scenario", default="randomized",
                   help="nominal | registration | recontact | randomized (default)")
    p.add_argument("--timesteps", type=int, default=200_000, help="env steps (default 200k)")
    p.add_argument("--n-envs", type=int, default=1,
                   help="parallel envs; > 1 runs them in subprocesses (default 1)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="directory for the model, logs and plots")
    p.add_argument("--robot", default="ur10", choices=["ur10", "ur5"])
    p.add_argument("--base", default="reference", help="base controller: reference | naive")
    p.add_argument("--force-scale", type=float, default=2.0,
                   help="force setpoint correction at full residual [N] (default 2)")
    p.add_argument("--force-offset-time-constant", type=float, default=0.3,
                   help="low-pass of the force offset towards the agent's target [s] "
                        "(default 0.3)")
    p.add_argument("--linear-scale", type=float, default=0.0,
                   help="tool-frame linear velocity at full residual [m/s] (default 0: "
                        "force-only residual, the best in the benchmark; e.g. 0.005)")
    p.add_argument("--angular-scale", type=float, default=0.0,
                   help="tool-frame angular velocity at full residual [rad/s] (default 0; "
                        "e.g. 0.05)")
    p.add_argument("--force-reward-scale", type=float, default=25.0,
                   help="reward shaping: multiply the env's force term (default 25, as in "
                        "benchmarks/bench_residual.py: at weight 1 a 1 N error costs 0.01 per "
                        "step and drowns in the path term; 1: the env reward exactly)")
    p.add_argument("--gamma", type=float, default=0.99, help="discount factor (default 0.99)")
    p.add_argument("--learning-starts", type=int, default=5_000,
                   help="off-policy: random steps before learning (default 5000)")
    p.add_argument("--eval-every", type=int, default=10_000, help="env steps between evals")
    p.add_argument("--eval-episodes", type=int, default=10,
                   help="episodes per periodic evaluation (default 10; best/ is chosen on them)")
    p.add_argument("--checkpoint-every", type=int, default=50_000,
                   help="env steps between checkpoints")
    p.add_argument("--tensorboard", action="store_true",
                   help="also log to DIR/tensorboard (needs the tensorboard package)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from baselines.residual import ResidualSettings
    from baselines.training import TrainingSettings, train

    try:
        settings = TrainingSettings(
            algo=args.algo, scenario=args.scenario, timesteps=args.timesteps,
            n_envs=args.n_envs, seed=args.seed, robot=args.robot,
            gamma=args.gamma, learning_starts=args.learning_starts,
            eval_every_steps=args.eval_every,
            eval_episodes=args.eval_episodes, checkpoint_every_steps=args.checkpoint_every,
            tensorboard=args.tensorboard, progress_bar=not args.no_progress)
        residual = ResidualSettings(base=args.base, force_scale_N=args.force_scale,
                                    force_offset_time_constant_s=args.force_offset_time_constant,
                                    linear_scale_mps=args.linear_scale,
                                    angular_scale_rad_s=args.angular_scale,
                                    force_reward_scale=args.force_reward_scale)
        if settings.tensorboard:
            from baselines.training import check_tensorboard

            check_tensorboard()
    except ValueError as exc:
        print(f"surface-finish train: {exc}", file=sys.stderr)
        return 2
    result = train(settings, residual, args.out)
    last = result.evaluations[-1]
    base = result.base_metrics[residual.base]
    print(f"trained {settings.algo.upper()} for {result.timesteps} steps in "
          f"{result.wall_time_s:.0f} s -> {result.out_dir}")
    print(f"  eval force RMSE {last['force_rmse_N']:.3f} N ({residual.base} alone "
          f"{base['force_rmse_N']:.3f} N), path RMSE {last['path_rmse_m'] * 1e3:.3f} mm "
          f"({base['path_rmse_m'] * 1e3:.3f} mm), completion {last['completion_rate']:.2f}")
    return 0
