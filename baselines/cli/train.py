"""``surface-finish train``: a residual RL agent (SB3) on top of the reference controller.

Defaults are those of ``TrainingSettings`` and ``ResidualSettings`` (read from them): the
command with only ``--out`` trains the agent ``train(TrainingSettings(), ResidualSettings())``
trains, the force-only residual of the README.
"""

from __future__ import annotations

import argparse

from baselines.cli.common import (
    add_field_argument,
    add_schedule_arguments,
    check_workpiece,
    choices_text,
    fail,
)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    from baselines.algorithms import ALGORITHMS
    from baselines.residual import BASE_POLICIES, ResidualSettings
    from baselines.training import TrainingSettings
    from planners.parts import BUILTIN_PARTS
    from planners.robot import ROBOT_URDFS
    from surface_finish_env.scenarios import SCENARIOS

    p = subparsers.add_parser(
        "train", help="train a residual RL agent on top of a model-based controller",
        description=__doc__)
    t, r = TrainingSettings, ResidualSettings
    add_field_argument(p, "--algo", t, "algo", choices_text(ALGORITHMS), choices=ALGORITHMS)
    add_field_argument(p, "--scenario", t, "scenario", "training scenario",
                       choices=sorted(SCENARIOS))
    add_field_argument(p, "--timesteps", t, "timesteps", "env steps", type=int)
    add_field_argument(p, "--n-envs", t, "n_envs", "parallel envs; > 1 runs them in "
                       "subprocesses", type=int)
    add_field_argument(p, "--seed", t, "seed", "seed of the model and the training envs",
                       type=int)
    add_field_argument(p, "--robot", t, "robot", "robot", choices=sorted(ROBOT_URDFS))
    add_field_argument(p, "--workpiece", t, "workpiece", "part: a built-in name ("
                       f"{', '.join(BUILTIN_PARTS)}) or a part file at the robot's default "
                       "placement", metavar="SOURCE")
    add_field_argument(p, "--base", r, "base", "base controller", choices=BASE_POLICIES)
    add_field_argument(p, "--force-scale", r, "force_scale_N",
                       "force setpoint offset at full residual [N]", type=float)
    add_field_argument(p, "--force-offset-time-constant", r, "force_offset_time_constant_s",
                       "low-pass of the force offset towards the agent's target [s]",
                       type=float)
    add_field_argument(p, "--normal-scale", r, "normal_scale_mps",
                       "velocity along the tool axis at full residual [m/s] (0: off)",
                       type=float)
    add_field_argument(p, "--linear-scale", r, "linear_scale_mps",
                       "tool-frame velocity across the tool axis at full residual [m/s] (0: off)",
                       type=float)
    add_field_argument(p, "--angular-scale", r, "angular_scale_rad_s",
                       "tool-frame angular velocity at full residual [rad/s] (0: off)",
                       type=float)
    add_field_argument(p, "--force-reward-scale", r, "force_reward_scale",
                       "reward shaping: the env's force term times this (1: the env reward)",
                       type=float)
    add_field_argument(p, "--gamma", t, "gamma", "discount factor", type=float)
    add_schedule_arguments(p, t)
    p.add_argument("--out", required=True, help="directory for the model, logs and plots")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an earlier run in --out (its model, logs, checkpoints and "
                        "best/ are removed first; without it an existing run is refused)")
    p.add_argument("--tensorboard", action="store_true",
                   help="also log to DIR/tensorboard (needs the tensorboard package)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from baselines.cli.common import check_seed
    from baselines.files import OutputPathError
    from baselines.residual import ResidualSettings
    from baselines.training import TrainingSettings, prepare_output_dir, train

    try:
        check_seed(args.seed, "--seed")
        settings = TrainingSettings(
            algo=args.algo, scenario=args.scenario, timesteps=args.timesteps,
            n_envs=args.n_envs, seed=args.seed, robot=args.robot, workpiece=args.workpiece,
            gamma=args.gamma, learning_starts=args.learning_starts,
            eval_every_steps=args.eval_every_steps, eval_episodes=args.eval_episodes,
            checkpoint_every_steps=args.checkpoint_every_steps,
            tensorboard=args.tensorboard, progress_bar=not args.no_progress)
        residual = ResidualSettings(
            base=args.base, force_scale_N=args.force_scale_N,
            force_offset_time_constant_s=args.force_offset_time_constant_s,
            normal_scale_mps=args.normal_scale_mps, linear_scale_mps=args.linear_scale_mps,
            angular_scale_rad_s=args.angular_scale_rad_s,
            force_reward_scale=args.force_reward_scale)
        check_workpiece(settings.robot, settings.workpiece)
        if settings.tensorboard:
            from baselines.training import check_tensorboard

            check_tensorboard()
        prepare_output_dir(args.out, overwrite=args.overwrite)  # missing parents are made
    except (ValueError, OutputPathError) as exc:
        return fail("train", exc)
    result = train(settings, residual, args.out)
    last = result.evaluations[-1]
    base = result.base_metrics[residual.base]
    print(f"trained {settings.algo.upper()} for {result.timesteps} steps in "
          f"{result.wall_time_s:.0f} s -> {result.out_dir}")
    print(f"  eval force RMSE {last['force_rmse_N']:.3f} N ({residual.base} alone "
          f"{base['force_rmse_N']:.3f} N), path RMSE {last['path_rmse_m'] * 1e3:.3f} mm "
          f"({base['path_rmse_m'] * 1e3:.3f} mm), completion {last['completion_rate']:.2f}")
    return 0
